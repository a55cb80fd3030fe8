// activesense-api: the REST front-end and system of record (see server.hpp, results_db.hpp,
// bridge.hpp). Flags as the other services (services/shared); exit 2 for bad flags or a database
// it must not open (a newer schema), 1 for a failure while running, 0 after SIGTERM/SIGINT.
#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <thread>

#include "bridge.hpp"
#include "metrics.hpp"
#include "results_db.hpp"
#include "server.hpp"
#include "service_flags.hpp"

namespace {

constexpr const char* kHelp = R"(usage: activesense-api [FLAGS]

Serves the experiment API (/api/v1, JSON) over HTTP and keeps every experiment, batch, policy
version and evaluation in an SQLite database; meets learners and workers over DDS only.

  --listen HOST:PORT     where to listen (default 127.0.0.1:8080); port 0: any free port. The
                         bound address is printed as "listening on http://HOST:PORT"
  --port-file FILE       also write the bound port to FILE
  --db PATH              the results database (default activesense.sqlite)
  --learner-timeout-s S  a learner without a heartbeat for S seconds is gone (default 5)
  --threads N            requests served at once (default 8)
  --max-queue N          connections waiting beyond them before 503 (default 64)
  --max-body-bytes N     largest request body (default 1048576)
  --dashboard-dir DIR    the dashboard's files, served at / (default: PREFIX/share/activesense/
                         dashboard next to an installed binary, else the source tree's
                         services/api/dashboard)
  --chart-js FILE        the chart library served as /dashboard/chart.js (default Debian's
                         libjs-chart.js, /usr/share/javascript/chart.js/chart.min.js)
)";

}  // namespace

int run_api(int argc, char** argv) {
  using namespace activesense;
  std::vector<std::string> args(argv + 1, argv + argc);
  const std::set<std::string> with_value = {
      "listen",         "port-file",     "db",      "learner-timeout-s", "threads", "max-queue",
      "max-body-bytes", "dashboard-dir", "chart-js"};
  auto flags = service::parse_service_flags(args, with_value, {});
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
  auto domain = service::domain_options(flags.value());
  if (!domain) return fail(domain.error());
  // An unusable Cyclone configuration is the operator's input: say so (exit 2) before the database
  // is created. The probe's domain goes with it; the bridge makes its own.
  if (auto probe = dds::Participant::create(domain.value()); !probe) return fail(probe.error());
  const std::string db_path = flags->get("db").value_or("activesense.sqlite");
  const auto port_file = flags->get("port-file");
  if (port_file)
    if (Status s = cli::check_output_file("port-file", *port_file); !s) return fail(s.error());

  service::install_stop_handlers();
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
  std::cout << "listening on http://" << o.host << ":" << port.value() << std::endl;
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
