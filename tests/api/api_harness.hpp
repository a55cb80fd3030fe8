// What the API tests share: an activesense-api process on a free port with a database file of
// its own (in a fresh directory under the build tree), httplib clients to it, and small helpers
// to submit and to count rows in the database file directly.
#pragma once

#include <gtest/gtest.h>
#include <httplib.h>
#include <sqlite3.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "support/api_token.hpp"
#include "support/child_process.hpp"

namespace activesense::api_test {

namespace fs = std::filesystem;
using Json = nlohmann::json;
using testing_support::ChildProcess;

inline fs::path fresh_dir(const std::string& name) {
  const fs::path dir =
      fs::temp_directory_path() / ("activesense-api-test-" + std::to_string(getpid()) + "-" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// A small valid configuration (the experiment never runs in most tests).
inline Json small_config(int max_batches = 2) {
  return Json{{"training", {{"max_batches", max_batches}, {"episodes_per_batch", 2}}}};
}

// A new token of `scope` (read or write) in the database at db_path.
inline std::string make_token(const std::string& db_path, const std::string& scope,
                              const std::vector<std::string>& extra = {}) {
  return testing_support::make_api_token(ACTIVESENSE_API, db_path, scope, extra);
}

class ApiProcess {
 public:
  // `probe`: one request before the constructor returns (see below). A test of what the API's
  // threads hold turns it off: the probe's connection may still hold the one thread of
  // `--threads 1` when the test's own connections arrive (seen in CI as a 200 instead of a 503).
  ApiProcess(const fs::path& dir, std::vector<std::string> extra = {},
             const std::string& tag = "api", bool probe = true)
      : dir_(dir), port_file_(dir / (tag + ".port")) {
    // A refused request's connection is closed by the API while the client may still write.
    std::signal(SIGPIPE, SIG_IGN);
    fs::remove(port_file_);
    // Every route but /healthz, /version, /metrics and the dashboard's files needs a token: the
    // tests' clients carry a write token made before the API starts.
    token_ = make_token((dir / "results.sqlite").string(), "write");
    std::vector<std::string> args = {"--db", (dir / "results.sqlite").string(), "--port-file",
                                     port_file_.string()};
    // Any free port on 127.0.0.1 unless the test names where.
    if (std::find(extra.begin(), extra.end(), "--listen") == extra.end())
      args.insert(args.end(), {"--listen", "127.0.0.1:0"});
    // A DDS domain of the API tests' own (150-164) unless the test names one.
    if (std::find(extra.begin(), extra.end(), "--domain") == extra.end())
      extra.insert(extra.end(), {"--domain", "150"});
    args.insert(args.end(), extra.begin(), extra.end());
    child_ = std::make_unique<ChildProcess>(ACTIVESENSE_API, args, (dir / (tag + ".log")).string());
    const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    while (std::chrono::steady_clock::now() < end && child_->running()) {
      std::ifstream in(port_file_);
      if (in >> port_ && port_ > 0) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    // One request from the thread that made the API, before any test starts its client threads:
    // it shows the API answers, and it makes Debian's cpp-httplib (not built for TSan) initialise
    // its function-local static regexes (the response-line parser) here. Initialised first inside
    // two client threads at once, the library's once-guard is invisible to ThreadSanitizer and the
    // regex's construction reads as a race (seen in CI on the pagination test).
    if (port_ > 0 && probe) {
      httplib::Client probe_client("127.0.0.1", port_);
      probe_client.set_connection_timeout(5, 0);
      probe_client.set_read_timeout(20, 0);
      const auto r = probe_client.Get("/healthz");
      if (!r || r->status != 200) port_ = 0;
    }
  }
  bool up() const { return port_ > 0; }
  int port() const { return port_; }
  std::string db_path() const { return (dir_ / "results.sqlite").string(); }
  ChildProcess& process() { return *child_; }
  // The write token the clients carry.
  const std::string& token() const { return token_; }
  // A client with the write token (`with_token` false: none).
  std::unique_ptr<httplib::Client> client(bool with_token = true) const {
    auto c = std::make_unique<httplib::Client>("127.0.0.1", port_);
    if (with_token) c->set_bearer_token_auth(token_.c_str());
    c->set_tcp_nodelay(true);
    c->set_read_timeout(20, 0);
    c->set_connection_timeout(5, 0);
    return c;
  }

 private:
  fs::path dir_, port_file_;
  std::unique_ptr<ChildProcess> child_;
  int port_ = 0;
  std::string token_;
};

inline Json body_of(const httplib::Result& r) {
  if (!r) return Json();
  try {
    return Json::parse(r->body);
  } catch (const Json::exception&) {
    return Json();
  }
}

inline httplib::Result post_json(httplib::Client& c, const std::string& path, const Json& body) {
  return c.Post(path.c_str(), body.dump(), "application/json");
}

// Rows of a table in the database file, read with a connection of the test's own.
inline long long count_rows(const std::string& db_path, const std::string& table) {
  sqlite3* db = nullptr;
  long long n = -1;
  if (sqlite3_open_v2(db_path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr) == SQLITE_OK) {
    sqlite3_busy_timeout(db, 5000);
    sqlite3_stmt* s = nullptr;
    const std::string sql = "SELECT count(*) FROM " + table + ";";
    if (sqlite3_prepare_v2(db, sql.c_str(), -1, &s, nullptr) == SQLITE_OK &&
        sqlite3_step(s) == SQLITE_ROW)
      n = sqlite3_column_int64(s, 0);
    sqlite3_finalize(s);
  }
  sqlite3_close(db);
  return n;
}

inline std::string submit_ok(httplib::Client& c, const Json& body) {
  auto r = post_json(c, "/api/v1/experiments", body);
  EXPECT_TRUE(r) << "no answer";
  if (!r) return "";
  EXPECT_EQ(r->status, 201) << r->body;
  return body_of(r).value("id", "");
}

}  // namespace activesense::api_test
