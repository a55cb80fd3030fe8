// Bearer tokens against a real activesense-api over a real socket (DDS domain 105): every route ×
// {none, malformed, wrong secret, revoked, expired, read, write}, hostile Authorization headers,
// 10,000 tokens in the table, the per-token request rate, the log of who wrote what, and the
// `activesense-api token` subcommands' bad input.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sqlite3.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <functional>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "api_harness.hpp"

namespace activesense::api_test {
namespace {

struct Ran {
  int code;
  std::string log;
};
Ran token_command(const fs::path& dir, const std::vector<std::string>& args) {
  static int n = 0;
  ChildProcess p(ACTIVESENSE_API, args, (dir / ("token-" + std::to_string(++n) + ".log")).string());
  const int code = p.wait(30.0);
  return {code, p.log()};
}

// The id part of a token's text (as_<id>_<secret>).
std::string id_of(const std::string& token) { return token.substr(3, 12); }

// One SQL statement on the database file, with a connection of the test's own.
bool exec_sql(const std::string& db_path, const std::string& sql) {
  sqlite3* db = nullptr;
  bool ok = sqlite3_open(db_path.c_str(), &db) == SQLITE_OK;
  if (ok) {
    sqlite3_busy_timeout(db, 10000);
    ok = sqlite3_exec(db, sql.c_str(), nullptr, nullptr, nullptr) == SQLITE_OK;
  }
  sqlite3_close(db);
  return ok;
}

// One request written on a TCP connection as it is, and all that comes back until it closes.
std::string raw_exchange(int port, const std::string& request) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  std::string out;
  if (connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 &&
      write(fd, request.data(), request.size()) == static_cast<ssize_t>(request.size())) {
    char buf[4096];
    for (ssize_t n; (n = read(fd, buf, sizeof buf)) > 0;)
      out.append(buf, static_cast<std::size_t>(n));
  }
  close(fd);
  return out;
}

enum class Cred { kNone, kMalformed, kWrongSecret, kRevoked, kExpired, kRead, kWrite };
const char* name_of(Cred c) {
  switch (c) {
    case Cred::kNone:
      return "none";
    case Cred::kMalformed:
      return "malformed";
    case Cred::kWrongSecret:
      return "wrong secret";
    case Cred::kRevoked:
      return "revoked";
    case Cred::kExpired:
      return "expired";
    case Cred::kRead:
      return "read";
    case Cred::kWrite:
      return "write";
  }
  return "?";
}

struct RouteCase {
  std::string method;
  // The path, given a fresh experiment id when the route needs one.
  std::function<std::string(const std::string& id)> path;
  int authorized;  // what a token with the scope gets
  bool open = false;
  bool stopped_first = false;  // the experiment is stopped before the request (DELETE)
};

TEST(ApiAuth, EveryRouteAgainstEveryKindOfCredential) {
  const fs::path dir = fresh_dir("auth-matrix");
  ApiProcess api(dir, {"--domain", "105"});
  ASSERT_TRUE(api.up());
  const std::string db = api.db_path();
  std::map<Cred, std::string> token;
  token[Cred::kRead] = make_token(db, "read");
  token[Cred::kRevoked] = make_token(db, "write");
  token[Cred::kExpired] = make_token(db, "write", {"--expires-in", "1d"});
  token[Cred::kWrite] = make_token(db, "write");
  for (auto& [c, t] : token) ASSERT_FALSE(t.empty()) << name_of(c);
  token[Cred::kMalformed] = "not-a-token";
  // The read token's id with a secret one digit off.
  std::string wrong = token[Cred::kRead];
  wrong.back() = wrong.back() == '0' ? '1' : '0';
  token[Cred::kWrongSecret] = wrong;
  ASSERT_EQ(token_command(dir, {"token", "revoke", id_of(token[Cred::kRevoked]), "--db", db}).code,
            0);
  // Expired an hour ago (written directly rather than waited for).
  ASSERT_TRUE(exec_sql(db,
                       "UPDATE tokens SET expires_at_s = strftime('%s','now') - 3600 WHERE "
                       "id = '" +
                           id_of(token[Cred::kExpired]) + "';"));

  auto admin = api.client();
  const auto fresh_experiment = [&](bool stopped) {
    const std::string id = submit_ok(*admin, Json{{"config", small_config()}});
    if (stopped) {
      EXPECT_EQ(admin->Post(("/api/v1/experiments/" + id + "/stop").c_str())->status, 200);
    }
    return id;
  };
  const auto under = [](const std::string& suffix) {
    return [suffix](const std::string& id) { return "/api/v1/experiments/" + id + suffix; };
  };
  const auto fixed = [](const std::string& p) { return [p](const std::string&) { return p; }; };
  const std::vector<RouteCase> routes = {
      {"GET", fixed("/api/v1/experiments"), 200},
      {"POST", fixed("/api/v1/experiments"), 201},
      {"GET", under(""), 200},
      {"DELETE", under(""), 200, false, true},
      {"POST", under("/stop"), 200},
      {"GET", under("/batches"), 200},
      {"GET", under("/evaluations"), 200},
      {"GET", under("/policies"), 200},
      {"GET", under("/policies/latest"), 404},  // past authentication: no policy yet
      {"GET", under("/warm-start"), 404},
      {"GET", fixed("/api/v1/workers"), 200},
      {"GET", fixed("/healthz"), 200, true},
      {"GET", fixed("/api/v1/healthz"), 200, true},
      {"GET", fixed("/version"), 200, true},
      {"GET", fixed("/metrics"), 200, true},
      {"GET", fixed("/"), 200, true},
      {"GET", fixed("/dashboard/dashboard.js"), 200, true},
  };
  for (Cred c : {Cred::kNone, Cred::kMalformed, Cred::kWrongSecret, Cred::kRevoked, Cred::kExpired,
                 Cred::kRead, Cred::kWrite}) {
    for (const RouteCase& r : routes) {
      const std::string id = fresh_experiment(r.stopped_first);
      const std::string path = r.path(id);
      auto client = api.client(/*with_token=*/false);
      if (c != Cred::kNone) client->set_bearer_token_auth(token[c].c_str());
      httplib::Result res =
          r.method == "GET"      ? client->Get(path.c_str())
          : r.method == "DELETE" ? client->Delete(path.c_str())
          : path == "/api/v1/experiments"
              ? client->Post(path.c_str(), Json{{"config", small_config()}}.dump(),
                             "application/json")
              : client->Post(path.c_str());
      const std::string what = std::string(name_of(c)) + " " + r.method + " " + path;
      ASSERT_TRUE(res) << what;
      const bool writes = r.method != "GET";
      int expected = r.authorized;
      if (!r.open) {
        if (c != Cred::kRead && c != Cred::kWrite)
          expected = 401;
        else if (c == Cred::kRead && writes)
          expected = 403;
      }
      EXPECT_EQ(res->status, expected) << what << ": " << res->body;
      if (expected == 401) {
        EXPECT_EQ(body_of(res).value("error_code", ""), "UNAUTHENTICATED") << what;
        EXPECT_EQ(
            res->get_header_value("WWW-Authenticate").rfind("Bearer realm=\"activesense\"", 0), 0u)
            << what;
      }
      if (expected == 403) {
        EXPECT_EQ(body_of(res).value("error_code", ""), "FORBIDDEN") << what;
      }
      // Nothing a refused write asked for happened.
      if (expected == 401 || expected == 403) {
        if (r.method == "DELETE" || path.find("/stop") != std::string::npos) {
          auto row = admin->Get(("/api/v1/experiments/" + id).c_str());
          ASSERT_TRUE(row);
          EXPECT_EQ(row->status, 200) << what;
          EXPECT_EQ(body_of(row).value("state", ""), r.stopped_first ? "STOPPED" : "PENDING")
              << what;
        }
      }
    }
  }
  // HEAD is a read.
  auto reader = api.client(false);
  reader->set_bearer_token_auth(token[Cred::kRead].c_str());
  EXPECT_EQ(reader->Head("/api/v1/experiments")->status, 200);
  EXPECT_EQ(api.client(false)->Head("/api/v1/experiments")->status, 401);
  // The log names who wrote (the token's id), never a token's secret.
  const std::string log = api.process().log();
  EXPECT_NE(log.find("token " + id_of(token[Cred::kWrite]) + " POST /api/v1/experiments -> 201"),
            std::string::npos)
      << log;
  EXPECT_NE(log.find("token " + id_of(token[Cred::kRead]) + " refused POST"), std::string::npos);
  for (Cred c : {Cred::kRead, Cred::kWrite, Cred::kRevoked})
    EXPECT_EQ(log.find(token[c].substr(16)), std::string::npos) << name_of(c);
}

TEST(ApiAuth, HostileAuthorizationHeadersAreRefusedAndTheApiServesOn) {
  const fs::path dir = fresh_dir("auth-hostile");
  ApiProcess api(dir, {"--domain", "105"});
  ASSERT_TRUE(api.up());
  const std::string good = api.token();
  const std::vector<std::string> headers = {
      "Bearer",
      "Bearer ",
      "Basic dXNlcjpwYXNz",
      "Bearer  " + good,
      "Bearer " + good.substr(0, good.size() - 1),
      "Bearer " + good + "0",
      "Bearer as_../../../etc_" + std::string(64, 'a'),
      "Bearer as_" + id_of(good) + "_" + std::string(62, 'a') +
          "\xc3\xa9",  // non-ASCII, right length
      "Bearer " + std::string(good.begin(), good.begin() + 3) + "AAAAAAAAAAAA" + good.substr(15),
      "Bearer " + good.substr(0, 3) + id_of(good) + "_" + std::string(64, 'A'),  // upper-case hex
      "Bearer " + std::string(100 * 1024, 'a'),
  };
  for (const std::string& h : headers) {
    auto c = api.client(false);
    c->set_default_headers({{"Authorization", h}});
    auto r = c->Get("/api/v1/experiments");
    const std::string what = h.substr(0, 60) + " (" + std::to_string(h.size()) + " bytes)";
    // httplib itself refuses a header line it cannot read (400 / no answer for 100 kB); every
    // answer it does give is a refusal.
    if (r) {
      EXPECT_TRUE(r->status == 401 || r->status == 400 || r->status == 431) << what << r->status;
    } else {
      EXPECT_GT(h.size(), 8192u) << what << ": no answer";
    }
  }
  // Two Authorization headers, even with the right token in both, and a NUL inside the token:
  // written on a raw socket (httplib's client sends neither).
  for (const std::string& extra :
       {"Authorization: Bearer " + good + "\r\nAuthorization: Bearer " + good + "\r\n",
        "Authorization: Bearer " + good.substr(0, 20) + std::string(1, '\0') + good.substr(21) +
            "\r\n"}) {
    const std::string answer =
        raw_exchange(api.port(), "GET /api/v1/experiments HTTP/1.1\r\nHost: x\r\n" + extra +
                                     "Connection: close\r\n\r\n");
    const std::string line = answer.substr(0, answer.find('\r'));
    EXPECT_TRUE(line == "HTTP/1.1 401 Unauthorized" || line == "HTTP/1.1 400 Bad Request")
        << "'" << line << "'";
  }
  // The scheme's case does not matter, nor whitespace after the value (HTTP strips it); the right
  // token still works after all of the above.
  auto c = api.client(false);
  c->set_default_headers({{"Authorization", "bEaReR " + good + " "}});
  auto r = c->Get("/api/v1/experiments");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(api.client()->Get("/healthz")->status, 200);
}

TEST(ApiAuth, TenThousandTokensInTheTableAndAllStillWork) {
  const fs::path dir = fresh_dir("auth-many");
  ApiProcess api(dir, {"--domain", "106"});
  ASSERT_TRUE(api.up());
  // 10,000 rows of random-looking hashes, in one transaction.
  std::string sql = "BEGIN;";
  for (int i = 0; i < 10000; ++i) {
    char id[16];
    std::snprintf(id, sizeof id, "%012llx", 0x100000000ULL + static_cast<unsigned long long>(i));
    sql += "INSERT INTO tokens (id, hash, scope, created_at) VALUES ('" + std::string(id) +
           "', randomblob(32), 'read', '2026-01-01T00:00:00.000Z');";
  }
  sql += "COMMIT;";
  ASSERT_TRUE(exec_sql(api.db_path(), sql));
  const std::string read = make_token(api.db_path(), "read");
  ASSERT_FALSE(read.empty());
  auto c = api.client(false);
  c->set_bearer_token_auth(read.c_str());
  EXPECT_EQ(c->Get("/api/v1/experiments")->status, 200);
  EXPECT_EQ(api.client()->Get("/api/v1/experiments")->status, 200);
  // One of the planted ids with any secret is refused.
  auto planted = api.client(false);
  planted->set_bearer_token_auth(("as_000100000000_" + std::string(64, '0')).c_str());
  EXPECT_EQ(planted->Get("/api/v1/experiments")->status, 401);
  const Ran list = token_command(dir, {"token", "list", "--db", api.db_path(), "--json"});
  ASSERT_EQ(list.code, 0);
  const auto start = list.log.find('[');
  ASSERT_NE(start, std::string::npos);
  EXPECT_EQ(Json::parse(list.log.substr(start)).size(), 10002u);  // + the harness's and ours
}

TEST(ApiAuth, ThePerTokenRateAnswers429WithRetryAfterAndOtherTokensGoOn) {
  const fs::path dir = fresh_dir("auth-rate");
  // One request per 1000 s after a burst of 3: the fourth request cannot have been refilled.
  ApiProcess api(dir, {"--domain", "106", "--token-rate-per-s", "0.001", "--token-burst", "3"});
  ASSERT_TRUE(api.up());
  auto c = api.client();
  for (int i = 0; i < 3; ++i) EXPECT_EQ(c->Get("/api/v1/experiments")->status, 200) << i;
  auto r = c->Get("/api/v1/experiments");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 429);
  EXPECT_EQ(body_of(r).value("error_code", ""), "REQUEST_LIMIT_EXCEEDED");
  const std::string after = r->get_header_value("Retry-After");
  ASSERT_FALSE(after.empty());
  EXPECT_GT(std::stol(after), 0);
  // Open routes and other tokens are not counted against it.
  EXPECT_EQ(c->Get("/healthz")->status, 200);
  const std::string other = make_token(api.db_path(), "read");
  auto o = api.client(false);
  o->set_bearer_token_auth(other.c_str());
  EXPECT_EQ(o->Get("/api/v1/experiments")->status, 200);
  // Bad values of the flags are refused at start.
  for (const auto& args : std::vector<std::vector<std::string>>{{"--token-rate-per-s", "-1"},
                                                                {"--token-rate-per-s", "nan"},
                                                                {"--token-rate-per-s", "1e999"},
                                                                {"--token-burst", "0"},
                                                                {"--token-burst", "abc"}}) {
    std::vector<std::string> all = {"--listen", "127.0.0.1:0", "--db", (dir / "x.sqlite").string(),
                                    "--domain", "106"};
    all.insert(all.end(), args.begin(), args.end());
    const Ran run = token_command(dir, all);
    EXPECT_EQ(run.code, 2) << args[0] << " " << args[1] << ": " << run.log;
  }
}

// Debian's httplib takes any number of header lines of up to 8 KiB each (10 MB answered 200 when
// measured): the API refuses a request whose fields add up to more than --max-header-bytes.
TEST(ApiLimits, HeadersOverTheLimitAre431AndTheFlagIsChecked) {
  const fs::path dir = fresh_dir("limits-headers");
  ApiProcess api(dir, {"--domain", "106", "--max-header-bytes", "4096"});
  ASSERT_TRUE(api.up());
  httplib::Headers many;
  for (int i = 0; i < 10; ++i) many.emplace("X-Filler-" + std::to_string(i), std::string(500, 'a'));
  auto r = api.client()->Get("/api/v1/experiments", many);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 431);
  EXPECT_EQ(body_of(r).value("error_code", ""), "REQUEST_LIMIT_EXCEEDED");
  // On an open route too, and without a token: the limit comes first.
  EXPECT_EQ(api.client(false)->Get("/healthz", many)->status, 431);
  for (int i = 5; i < 10; ++i) many.erase("X-Filler-" + std::to_string(i));  // ~2.6 kB left
  EXPECT_EQ(api.client()->Get("/api/v1/experiments", many)->status, 200);
  for (const std::string v : {"0", "1023", "nan", "-1", "99999999999999999999", "2000000"}) {
    const Ran run =
        token_command(dir, {"--listen", "127.0.0.1:0", "--db", (dir / "x.sqlite").string(),
                            "--domain", "106", "--max-header-bytes", v});
    EXPECT_EQ(run.code, 2) << v << ": " << run.log;
  }
}

// A database an older API (schema 1: no tokens table, no unordered_samples column) left is migrated
// forward, keeping its data.
TEST(ApiAuth, ASchemaOneDatabaseIsMigratedToHoldTokens) {
  const fs::path dir = fresh_dir("auth-migrate");
  const std::string db = (dir / "results.sqlite").string();  // ApiProcess's file
  ASSERT_FALSE(make_token(db, "write").empty());
  ASSERT_TRUE(exec_sql(db,
                       "DROP TABLE tokens; ALTER TABLE experiments DROP COLUMN unordered_samples; "
                       "DELETE FROM schema_version WHERE version >= 2; "
                       "INSERT INTO experiments (id, fingerprint, name, config_json, state, "
                       "batches_total, max_attempts, created_at) VALUES ('exp-0123456789ab', 'f', "
                       "'old', '{}', 'SUCCEEDED', 1, 3, '2026-01-01T00:00:00.000Z');"));
  ASSERT_EQ(count_rows(db, "schema_version"), 1);
  const std::string token = make_token(db, "read");
  ASSERT_FALSE(token.empty());
  EXPECT_EQ(count_rows(db, "schema_version"), 3);
  EXPECT_EQ(count_rows(db, "tokens"), 1);
  ApiProcess api(dir, {"--domain", "106"});
  ASSERT_TRUE(api.up());
  auto c = api.client(false);
  c->set_bearer_token_auth(token.c_str());
  auto r = c->Get("/api/v1/experiments/exp-0123456789ab");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200) << r->body;
  const auto j = nlohmann::json::parse(r->body, nullptr, false);
  ASSERT_TRUE(j.is_object()) << r->body;
  EXPECT_EQ(j["name"], "old");
  EXPECT_EQ(j["progress"]["unordered_samples"], 0) << r->body;
}

TEST(ApiAuth, MetricsBehindAReadTokenByFlag) {
  const fs::path dir = fresh_dir("auth-metrics");
  ApiProcess api(dir, {"--domain", "106", "--metrics-need-token"});
  ASSERT_TRUE(api.up());
  EXPECT_EQ(api.client(false)->Get("/metrics")->status, 401);
  EXPECT_EQ(api.client()->Get("/metrics")->status, 200);
  EXPECT_EQ(api.client(false)->Get("/healthz")->status, 200);
}

TEST(ApiAuth, TokenSubcommandsRefuseBadInputWithExit2) {
  const fs::path dir = fresh_dir("auth-cli");
  const std::string db = (dir / "r.sqlite").string();
  const std::string made = make_token(db, "write");
  ASSERT_FALSE(made.empty());
  // The key file is the owner's alone.
  EXPECT_EQ(fs::status(db + ".token-key").permissions() & fs::perms::all,
            fs::perms::owner_read | fs::perms::owner_write);
  const std::vector<std::pair<std::vector<std::string>, std::string>> bad = {
      {{"token"}, "usage"},
      {{"token", "mint", "--db", db}, "unknown subcommand"},
      {{"token", "create", "--db", db}, "--scope"},
      {{"token", "create", "--db", db, "--scope", "admin"}, "--scope must be read or write"},
      {{"token", "create", "--db", db, "--scope", ""}, "--scope must be read or write"},
      {{"token", "create", "--db", db, "--scope", "read", "--expires-in", "-1d"}, "--expires-in"},
      {{"token", "create", "--db", db, "--scope", "read", "--expires-in", "nan"}, "--expires-in"},
      {{"token", "create", "--db", db, "--scope", "read", "--expires-in", "0s"}, "--expires-in"},
      {{"token", "create", "--db", db, "--scope", "read", "--expires-in", "10"}, "--expires-in"},
      {{"token", "create", "--db", db, "--scope", "read", "--expires-in", "1.5h"}, "--expires-in"},
      {{"token", "create", "--db", db, "--scope", "read", "--expires-in", "3651d"}, "--expires-in"},
      {{"token", "create", "--db", db, "--scope", "read", "--expires-in", "99999999999999999d"},
       "--expires-in"},
      {{"token", "create", "--db", db, "--scope", "read", "--bogus"}, "unknown flag"},
      {{"token", "revoke", "--db", db}, "needs the token's id"},
      {{"token", "revoke", "0123456789ab", "--db", db}, "no token 0123456789ab"},
      {{"token", "revoke", "../../etc", "--db", db}, "is not a token id"},
      {{"token", "revoke", made, "--db", db}, "is not a token id"},  // the token, not its id
      {{"token", "list", "--db", (dir / "none.sqlite").string()}, "no results database"},
  };
  for (const auto& [args, says] : bad) {
    const Ran r = token_command(dir, args);
    std::string shown;
    for (const auto& a : args) shown += a + " ";
    EXPECT_EQ(r.code, 2) << shown << r.log;
    EXPECT_NE(r.log.find(says), std::string::npos) << shown << r.log;
  }
  // Revoking twice is not an error; the list shows the state.
  EXPECT_EQ(token_command(dir, {"token", "revoke", id_of(made), "--db", db}).code, 0);
  const Ran again = token_command(dir, {"token", "revoke", id_of(made), "--db", db});
  EXPECT_EQ(again.code, 0);
  EXPECT_NE(again.log.find("revoked already"), std::string::npos) << again.log;
  const Ran list = token_command(dir, {"token", "list", "--db", db});
  EXPECT_EQ(list.code, 0);
  EXPECT_NE(list.log.find(id_of(made) + "  write  revoked"), std::string::npos) << list.log;
  EXPECT_EQ(list.log.find(made.substr(16)), std::string::npos) << "the secret is never listed";
  // A missing key is not made anew while tokens stored under it exist (it would void them all).
  fs::rename(db + ".token-key", db + ".token-key.saved");
  const Ran lost = token_command(dir, {"token", "create", "--db", db, "--scope", "read"});
  EXPECT_EQ(lost.code, 1);
  EXPECT_NE(lost.log.find("is missing, but the database holds 1 token(s)"), std::string::npos)
      << lost.log;
  EXPECT_FALSE(fs::exists(db + ".token-key"));
  const Ran server = token_command(dir, {"--listen", "127.0.0.1:0", "--db", db, "--domain", "106"});
  EXPECT_EQ(server.code, 2);
  EXPECT_NE(server.log.find("is missing"), std::string::npos) << server.log;
  fs::rename(db + ".token-key.saved", db + ".token-key");
  // A key file that is not a key is refused, not replaced.
  std::ofstream(db + ".token-key", std::ios::trunc) << "short";
  const Ran broken = token_command(dir, {"token", "create", "--db", db, "--scope", "read"});
  EXPECT_EQ(broken.code, 1);
  EXPECT_NE(broken.log.find("is not a key of 32 bytes"), std::string::npos) << broken.log;
}

}  // namespace
}  // namespace activesense::api_test
