// activesense-api: the REST front-end and system of record (see server.hpp, results_db.hpp,
// bridge.hpp). Flags as the other services (services/shared); exit 2 for bad flags or a database
// it must not open (a newer schema), 1 for a failure while running, 0 after SIGTERM/SIGINT.
#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <thread>

#include "access_tokens.hpp"
#include "bridge.hpp"
#include "metrics.hpp"
#include "results_db.hpp"
#include "server.hpp"
#include "service_flags.hpp"

namespace {

constexpr const char* kHelp = R"(usage: activesense-api [FLAGS]
       activesense-api token create|list|revoke ... (see activesense-api token --help)
       activesense-api signing-key show-public [--db PATH] [--signing-key FILE]

Serves the experiment API (/api/v1, JSON) over HTTP (or HTTPS) and keeps every experiment, batch, policy
version and evaluation in an SQLite database; meets learners and workers over DDS only.

  --listen HOST:PORT     where to listen (default 127.0.0.1:8080); port 0: any free port. The
                         bound address is printed as "listening on http[s]://HOST:PORT"
  --port-file FILE       also write the bound port to FILE
  --db PATH              the results database (default activesense.sqlite)
  --learner-timeout-s S  a learner without a heartbeat for S seconds is gone (default 5)
  --threads N            requests served at once (default 8)
  --max-queue N          connections waiting beyond them before 503 (default 64)
  --max-body-bytes N     largest request body (default 1048576)
  --max-header-bytes N   largest request header, all fields together (default 65536; over it:
                         431); one field line over 8 KiB is refused (400) by the HTTP library
  --dashboard-dir DIR    the dashboard's files, served at / (default: PREFIX/share/activesense/
                         dashboard next to an installed binary, else the source tree's
                         services/api/dashboard)
  --chart-js FILE        the chart library served as /dashboard/chart.js (default Debian's
                         libjs-chart.js, /usr/share/javascript/chart.js/chart.min.js)
  --token-key FILE       the key bearer tokens are stored under (default DB.token-key; made
                         with mode 0600 when missing). Every route but /healthz, /version, the
                         dashboard's files and /metrics needs a token (see `token create`)
  --metrics-need-token   /metrics needs a read token too
  --tls-cert PEM         serve HTTPS with this certificate (chain) ...
  --tls-key PEM          ... and its private key (both or neither; unencrypted PEM). Clients
                         then use https:// URLs (and --ca-cert for a private CA)
  --signing-key FILE     the Ed25519 key every policy file served is signed with (header
                         X-Policy-Signature; default DB.signing-key, made with mode 0600 when
                         missing). Robots verify with its public key: `signing-key show-public`
  --token-rate-per-s R   requests per second each token may make, beyond a burst (default 0: no
                         limit); over it: 429 with Retry-After
  --token-burst N        the burst (default 20)
)";

constexpr const char* kTokenHelp =
    R"(usage: activesense-api token create --scope read|write [--expires-in D] [--db PATH]
       activesense-api token list [--db PATH] [--json]
       activesense-api token revoke ID [--db PATH]

Bearer tokens of the API, kept in its database (no running API needed; a running one honours a
new or revoked token at its next request). `create` prints the new token on stdout, once: only
a hash of it is stored. read: GET routes; write: submit, stop and delete as well.

  --db PATH          the results database (default activesense.sqlite)
  --token-key FILE   the key tokens are stored under (default DB.token-key)
  --scope S          read or write
  --expires-in D     a lifetime: a whole number and s, m, h or d (e.g. 90d); default: none
  --json             list as JSON
)";

std::string utc_text(std::int64_t unix_s) {
  const std::time_t t = static_cast<std::time_t>(unix_s);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[64];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

// `activesense-api token ...`: exit 0, 2 for bad input (an unknown id too), 1 for a failure.
int run_token(const std::vector<std::string>& all) {
  using namespace activesense;
  const auto fail = [](const std::string& m, int code = 2) {
    std::cerr << "activesense-api token: " << m << '\n';
    return code;
  };
  if (all.size() < 2 || all[1] == "--help" || all[1] == "-h") {
    std::cout << kTokenHelp;
    return all.size() < 2 ? 2 : 0;
  }
  const std::string verb = all[1];
  if (verb != "create" && verb != "list" && verb != "revoke")
    return fail("unknown subcommand '" + verb.substr(0, 64) + "' (create, list or revoke)");
  std::vector<std::string> rest(all.begin() + 2, all.end());
  std::string revoke_id;
  if (verb == "revoke") {
    if (rest.empty() || rest[0].rfind("--", 0) == 0)
      return fail("revoke needs the token's id (see `token list`)");
    revoke_id = rest[0];
    rest.erase(rest.begin());
  }
  std::set<std::string> with_value = {"db", "token-key"}, switches = {"help"};
  if (verb == "create") with_value.insert({"scope", "expires-in"});
  if (verb == "list") switches.insert("json");
  auto flags = cli::parse_flags(rest, with_value, switches);
  if (!flags) return fail(flags.error());
  if (flags->has("help")) {
    std::cout << kTokenHelp;
    return 0;
  }
  const std::string db_path = flags->get("db").value_or("activesense.sqlite");
  const std::string key_path = flags->get("token-key").value_or(db_path + ".token-key");
  std::error_code ec;
  if (verb != "create" && !std::filesystem::is_regular_file(db_path, ec))
    return fail("no results database at " + db_path + " (see --db)");
  std::optional<api::Scope> scope;
  std::optional<std::int64_t> lifetime_s;
  if (verb == "create") {
    const auto text = flags->get("scope");
    if (!text) return fail("create needs --scope read or --scope write");
    scope = api::parse_scope(*text);
    if (!scope) return fail("--scope must be read or write, got '" + text->substr(0, 64) + "'");
    if (auto d = flags->get("expires-in")) {
      auto s = api::parse_duration_s(*d);
      if (!s) return fail("--expires-in: " + s.error());
      lifetime_s = s.value();
    }
  }
  if (verb == "revoke" && !api::parse_token("as_" + revoke_id + "_" + std::string(64, '0')))
    return fail("'" + revoke_id.substr(0, 64) +
                "' is not a token id (12 hex digits, as `token list` shows)");
  auto db = api::ResultsDb::open(db_path, 1);
  if (!db) return fail(db.error(), 1);
  if (verb == "list") {
    auto rows = db.value()->tokens();
    if (!rows) return fail(rows.error(), 1);
    const auto now_s = static_cast<std::int64_t>(std::time(nullptr));
    const auto state = [&](const api::TokenRow& t) {
      return t.revoked_at                                 ? "revoked"
             : t.expires_at_s && now_s >= *t.expires_at_s ? "expired"
                                                          : "active";
    };
    if (flags->has("json")) {
      nlohmann::json out = nlohmann::json::array();
      for (const auto& t : rows.value())
        out.push_back(
            {{"id", t.id},
             {"scope", t.scope},
             {"created_at", t.created_at},
             {"expires_at",
              t.expires_at_s ? nlohmann::json(utc_text(*t.expires_at_s)) : nlohmann::json(nullptr)},
             {"revoked_at", t.revoked_at ? nlohmann::json(*t.revoked_at) : nlohmann::json(nullptr)},
             {"state", state(t)}});
      std::cout << out.dump(2) << '\n';
      return 0;
    }
    std::cout << "id            scope  state    created                   expires\n";
    for (const auto& t : rows.value()) {
      std::string line = t.id + "  " + t.scope + (t.scope == "read" ? "   " : "  ") + state(t);
      line.resize(std::max<std::size_t>(line.size(), 30), ' ');
      line += " " + t.created_at + "  " + (t.expires_at_s ? utc_text(*t.expires_at_s) : "never");
      std::cout << line << '\n';
    }
    return 0;
  }
  if (verb == "revoke") {
    auto r = db.value()->revoke_token(revoke_id);
    if (!r) return fail(r.error(), 1);
    if (r.value() == api::ChangeOutcome::kNotFound)
      return fail("no token " + revoke_id + " in " + db_path + " (see `token list`)");
    if (r.value() == api::ChangeOutcome::kWrongState)
      std::cerr << "activesense-api token: " << revoke_id << " was revoked already\n";
    else
      std::cerr << "activesense-api token: revoked " << revoke_id << '\n';
    return 0;
  }
  auto stored = db.value()->tokens();
  if (!stored) return fail(stored.error(), 1);
  auto key = api::load_or_make_token_key(key_path, stored->size());
  if (!key) return fail(key.error(), 1);
  for (int attempt = 0; attempt < 3; ++attempt) {
    const api::TokenParts t = api::new_token();
    api::TokenRow row;
    row.id = t.id;
    row.hash = api::token_hash(key.value(), t.secret);
    row.scope = std::string(api::scope_name(*scope));
    row.created_at = api::now_rfc3339();
    if (lifetime_s) row.expires_at_s = static_cast<std::int64_t>(std::time(nullptr)) + *lifetime_s;
    auto added = db.value()->add_token(row);
    if (!added) return fail(added.error(), 1);
    if (!added.value()) continue;  // an id taken already (1 in 2^48)
    std::cout << api::token_text(t) << std::endl;
    std::cerr << "activesense-api token: made " << row.id << " (scope " << row.scope
              << (row.expires_at_s ? ", expires " + utc_text(*row.expires_at_s) : "")
              << "); it is shown only now\n";
    return 0;
  }
  return fail("no free token id after 3 tries", 1);
}

constexpr const char* kSigningKeyHelp =
    R"(usage: activesense-api signing-key show-public [--db PATH] [--signing-key FILE]

Prints the public key (PEM) of the key activesense-api signs policy files with, for robots
(`activesense policy act/pull --public-key FILE`); its key id goes to stderr. The key is made
(mode 0600) when it does not exist yet, as the API does at its first start.

  --db PATH            the results database (default activesense.sqlite)
  --signing-key FILE   the signing key (default DB.signing-key)
)";

// `activesense-api signing-key show-public`: exit 0, 2 for bad input, 1 for a key not usable.
int run_signing_key(const std::vector<std::string>& all) {
  using namespace activesense;
  const auto fail = [](const std::string& m, int code = 2) {
    std::cerr << "activesense-api signing-key: " << m << '\n';
    return code;
  };
  if (all.size() < 2 || all[1] == "--help" || all[1] == "-h") {
    std::cout << kSigningKeyHelp;
    return all.size() < 2 ? 2 : 0;
  }
  if (all[1] != "show-public")
    return fail("unknown subcommand '" + all[1].substr(0, 64) + "' (show-public)");
  auto flags = cli::parse_flags({all.begin() + 2, all.end()}, {"db", "signing-key"}, {"help"});
  if (!flags) return fail(flags.error());
  if (flags->has("help")) {
    std::cout << kSigningKeyHelp;
    return 0;
  }
  const std::string db_path = flags->get("db").value_or("activesense.sqlite");
  const std::string key_path = flags->get("signing-key").value_or(db_path + ".signing-key");
  auto key = PolicySigningKey::load_or_make(key_path);
  if (!key) return fail(key.error(), 1);
  std::cout << key->public_key().pem();
  std::cerr << "activesense-api signing-key: key id " << key->public_key().key_id() << " ("
            << key_path << ")\n";
  return std::cout ? 0 : 1;
}

}  // namespace

int run_api(int argc, char** argv) {
  using namespace activesense;
  std::vector<std::string> args(argv + 1, argv + argc);
  if (!args.empty() && args[0] == "token") return run_token(args);
  if (!args.empty() && args[0] == "signing-key") return run_signing_key(args);
  const std::set<std::string> with_value = {"listen",
                                            "port-file",
                                            "db",
                                            "learner-timeout-s",
                                            "threads",
                                            "max-queue",
                                            "max-body-bytes",
                                            "dashboard-dir",
                                            "chart-js",
                                            "token-key",
                                            "token-rate-per-s",
                                            "token-burst",
                                            "max-header-bytes",
                                            "signing-key",
                                            "tls-cert",
                                            "tls-key"};
  auto flags = service::parse_service_flags(args, with_value, {"metrics-need-token"});
  const auto fail = [](const std::string& m) {
    std::cerr << "activesense-api: " << m << '\n';
    return 2;
  };
  if (!flags) return fail(flags.error());
  if (flags->has("help")) {
    std::cout << kHelp << service::kDomainFlagsHelp << "  --help                 this text\n";
    return 0;
  }
  api::ServerOptions o;
  if (auto v = flags->get("listen")) {
    const auto colon = v->rfind(':');
    if (colon == std::string::npos || colon == 0)
      return fail("--listen must be HOST:PORT (e.g. 127.0.0.1:8080), got '" + *v + "'");
    o.host = v->substr(0, colon);
    auto port = cli::parse_number<int>("listen", v->substr(colon + 1), 0, 65535);
    if (!port) return fail(port.error() + " (the port)");
    o.port = port.value();
  }
  if (Status s = cli::read_number<int>(flags.value(), "threads", o.threads, 1, 1024); !s)
    return fail(s.error());
  if (Status s = cli::read_number<int>(flags.value(), "max-queue", o.max_queue, 0, 100000); !s)
    return fail(s.error());
  if (Status s = cli::read_number<std::size_t>(flags.value(), "max-body-bytes", o.max_body_bytes,
                                               1024, std::size_t{1} << 30);
      !s)
    return fail(s.error());
  if (Status s = cli::read_number<std::size_t>(flags.value(), "max-header-bytes",
                                               o.max_header_bytes, 1024, std::size_t{1} << 20);
      !s)
    return fail(s.error());
  double learner_timeout_s = 5;
  if (Status s = cli::read_number<double>(flags.value(), "learner-timeout-s", learner_timeout_s,
                                          0.1, 86400);
      !s)
    return fail(s.error());
  // A directory or file named on the command line must be there; the defaults may be missing
  // (the API then answers the dashboard's routes 404 and says so at start).
  o.dashboard.dir = flags->get("dashboard-dir").value_or(api::default_dashboard_dir());
  o.dashboard.chart_js_path =
      flags->get("chart-js").value_or("/usr/share/javascript/chart.js/chart.min.js");
  {
    std::error_code ec;
    if (flags->get("dashboard-dir") && !std::filesystem::is_directory(o.dashboard.dir, ec))
      return fail("--dashboard-dir " + o.dashboard.dir + " is not a directory");
    if (flags->get("chart-js") && !std::filesystem::is_regular_file(o.dashboard.chart_js_path, ec))
      return fail("--chart-js " + o.dashboard.chart_js_path + " is not a file");
    if (o.dashboard.dir.empty())
      std::cerr << "activesense-api: no dashboard files found (see --dashboard-dir); / is a 404\n";
    else if (!std::filesystem::is_regular_file(o.dashboard.chart_js_path, ec))
      std::cerr << "activesense-api: " << o.dashboard.chart_js_path
                << " is missing (apt-get install libjs-chart.js); the dashboard has no charts\n";
  }
  if (Status s =
          cli::read_number<double>(flags.value(), "token-rate-per-s", o.token_rate_per_s, 0, 1e6);
      !s)
    return fail(s.error());
  if (Status s = cli::read_number<double>(flags.value(), "token-burst", o.token_burst, 1, 1e6); !s)
    return fail(s.error());
  o.metrics_need_token = flags->has("metrics-need-token");
  {
    const auto cert = flags->get("tls-cert"), key = flags->get("tls-key");
    if (cert.has_value() != key.has_value())
      return fail("--tls-cert and --tls-key go together (HTTPS needs the certificate and its key)");
    if (cert) {
      auto checked = api::check_tls_files(*cert, *key);
      if (!checked) return fail(checked.error());
      if (!checked->warning.empty())
        std::cerr << "activesense-api: warning: " << checked->warning << '\n';
      o.tls_cert_path = *cert;
      o.tls_key_path = *key;
    }
  }
  auto domain = service::domain_options(flags.value(), "api");
  if (!domain) return fail(domain.error());
  // An unusable Cyclone configuration is the operator's input: say so (exit 2) before the database
  // is created. The probe's domain goes with it; the bridge makes its own.
  if (auto probe = dds::Participant::create(domain.value()); !probe) return fail(probe.error());
  const std::string db_path = flags->get("db").value_or("activesense.sqlite");
  const auto port_file = flags->get("port-file");
  if (port_file)
    if (Status s = cli::check_output_file("port-file", *port_file); !s) return fail(s.error());

  service::install_stop_handlers();
  // Cyclone's log (and with DDS Security its refusals) as the service's.
  service::DdsLog dds_log("activesense-api");
  // A client gone mid-answer must not end the process.
  std::signal(SIGPIPE, SIG_IGN);
  // One API per database: a second one would assign the same experiments again (SQLite would
  // let both write). The lock is the kernel's, so it ends with the process, however it ends.
  const std::string lock_path = db_path + ".lock";
  const int lock_fd = ::open(lock_path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (lock_fd < 0) return fail("cannot open " + lock_path + ": " + std::strerror(errno));
  if (::flock(lock_fd, LOCK_EX | LOCK_NB) != 0)
    return fail("another activesense-api already uses the database " + db_path + " (" + lock_path +
                " is locked)");
  auto db = api::ResultsDb::open(db_path, o.threads);
  if (!db) return fail(db.error());
  {
    auto stored = db.value()->tokens();
    if (!stored) return fail(stored.error());
    auto key = api::load_or_make_token_key(flags->get("token-key").value_or(db_path + ".token-key"),
                                           stored->size());
    if (!key) return fail(key.error());
    o.token_key = std::move(key.value());
    const std::string signing_path = flags->get("signing-key").value_or(db_path + ".signing-key");
    auto signing = PolicySigningKey::load_or_make(signing_path);
    if (!signing) return fail(signing.error());
    std::cerr << "activesense-api: policies are signed with key "
              << signing->public_key().key_id() << " (" << signing_path << ")\n";
    o.signing_key = std::move(signing.value());
  }
  api::Metrics metrics;
  api::BridgeOptions bo;
  bo.domain = domain.value();
  bo.learner_timeout_s = learner_timeout_s;
  auto bridge = api::Bridge::create(bo, *db.value(), metrics);
  if (!bridge) {
    std::cerr << "activesense-api: " << bridge.error() << '\n';
    return 1;
  }
  api::Bridge& b = *bridge.value();
  api::ServerHooks hooks;
  hooks.workers = [&b] { return b.workers_json(); };
  hooks.gauges = [&b] { return b.gauges(); };
  hooks.changed = [&b](const std::string& id) { b.notify(id); };
  api::ApiServer server(o, *db.value(), metrics, hooks);
  auto port = server.start();
  if (!port) {
    std::cerr << "activesense-api: " << port.error() << '\n';
    return 1;
  }
  std::cout << "listening on " << (o.tls_cert_path.empty() ? "http" : "https") << "://" << o.host << ":" << port.value() << std::endl;
  if (port_file) {
    std::ofstream out(*port_file);
    out << port.value() << '\n';
  }
  std::thread bridge_thread([&b] { b.run(service::stop_requested()); });
  while (!service::stop_requested().load())
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  server.stop();
  bridge_thread.join();
  return 0;
}

int main(int argc, char** argv) {
  try {
    return run_api(argc, argv);
  } catch (const std::exception& e) {
    std::cerr << "activesense-api: internal error: " << e.what() << '\n';
  } catch (...) {
    std::cerr << "activesense-api: internal error: an unknown exception\n";
  }
  return 2;
}
