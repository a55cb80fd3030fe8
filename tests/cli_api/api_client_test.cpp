// The command line's HTTP client and commands against a small cpp-httplib server in the test,
// on a real loopback socket, that answers in DESIGN13's JSON shapes — and misbehaves on purpose:
// error bodies, 404, 409, a refused connection, pagination across pages (and a server that never
// ends it), a non-JSON answer, a huge answer, terminal escapes in messages, a stalled answer. The
// commands run as the real `activesense` binary; hostile ids and bad flags must never reach the
// server (its request count stays 0).
#include "api_client.hpp"

#include <gtest/gtest.h>
#include <httplib.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "policy/policy_file.hpp"
#include "policy/policy_signature.hpp"
#include "results_tables.hpp"

namespace {

using activesense::ErrorKind;
using activesense::cli::ApiClient;
using activesense::cli::ClientOptions;
using activesense::cli::parse_api_url;
using nlohmann::json;

// A cpp-httplib server on 127.0.0.1, any free port, its routes set by the test.
class TestServer {
 public:
  explicit TestServer(const std::function<void(httplib::Server&)>& routes) {
    routes(server_);
    server_.set_tcp_nodelay(true);
    server_.set_keep_alive_timeout(1);
    // Counted before routing, so a count read after the client is done is complete.
    server_.set_pre_routing_handler([this](const httplib::Request&, httplib::Response&) {
      ++requests_;
      return httplib::Server::HandlerResponse::Unhandled;
    });
    port_ = server_.bind_to_any_port("127.0.0.1");
    thread_ = std::thread([this] { server_.listen_after_bind(); });
    while (!server_.is_running()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ~TestServer() {
    server_.stop();
    thread_.join();
  }
  std::string url() const { return "http://127.0.0.1:" + std::to_string(port_); }
  int requests() const { return requests_.load(); }

 private:
  httplib::Server server_;
  std::thread thread_;
  int port_ = 0;
  std::atomic<int> requests_{0};
};

ApiClient client_for(const std::string& url, ClientOptions options = {}) {
  auto u = parse_api_url(url, "test");
  EXPECT_TRUE(u) << u.error();
  return ApiClient(u.value(), options);
}

void answer_error(httplib::Response& res, int status, const std::string& code,
                  const std::string& message) {
  res.status = status;
  res.set_content(json{{"error_code", code}, {"message", message}}.dump(), "application/json");
}

json summary(int episodes, int goals, double ret) {
  return {{"episodes", episodes},
          {"goals", goals},
          {"misses", episodes - goals},
          {"miss_distance_mean_cm", 12.5},
          {"miss_distance_sd_cm", 3.25},
          {"kick_failures", 0},
          {"lost_balls", 0},
          {"time_limits", 0},
          {"success_ratio", double(goals) / episodes},
          {"success_ci95", 0.125},
          {"return_mean", ret},
          {"return_ci95", 1.5}};
}

// The results of an experiment as DESIGN13 gives them: tuning, the Table-1 rows, paired rows.
json results_json() {
  return {{"tuning",
           {{{"strategy", "pointing"},
             {"points",
              {{{"params", {{"pointing", {{"goal_bearing_entropy_threshold", 0.5}}}}},
                {"summary", summary(4, 1, -3.0)}},
               {{"params", {{"pointing", {{"goal_bearing_entropy_threshold", 1.0}}}}},
                {"summary", summary(4, 2, -1.0)}}}},
             {"best", 1}}}},
          {"evaluation",
           {{{"policy", "learned"}, {"summary", summary(4, 3, 2.25)}},
            {{"policy", "pointing"}, {"summary", summary(4, 2, -1.5)}},
            {{"policy", "a-much-longer-baseline-name"}, {"summary", summary(4, 1, -10.0)}}}},
          {"paired",
           {{{"a", "learned"},
             {"b", "pointing"},
             {"episodes", 4},
             {"return_difference", {{"mean", 3.75}, {"ci95", {0.5, 7.0}}}},
             {"goals", {{"a_only", 2}, {"b_only", 1}, {"mcnemar_p", 1.0}}}}}}};
}

std::string valid_policy_text(std::int64_t version) {
  activesense::PolicyFile f;
  f.experiment = "exp-000000000001";
  f.policy_version = version;
  f.policy.weights.assign(static_cast<std::size_t>(f.policy.basis.size()), 0.25);
  return activesense::policy_to_json(f).dump(2);
}

// The key the fake API signs policies with, and its public half as a file for --public-key.
const activesense::PolicySigningKey& fake_signing_key() {
  static const auto key = activesense::PolicySigningKey::from_seed(std::string(32, 'f')).value();
  return key;
}
std::string fake_public_key_file() {
  const std::string path = testing::TempDir() + "/fake_api_" + std::to_string(getpid()) + ".pub";
  std::ofstream(path) << fake_signing_key().public_key().pem();
  return path;
}

// The API's routes and JSON shapes (DESIGN13 "The API"), in memory. Every GET of an experiment
// moves it one step along its script: PENDING, three training steps, tuning, evaluation, done.
class FakeApi {
 public:
  FakeApi() : server_([this](httplib::Server& s) { routes(s); }) {}
  std::string url() const { return server_.url(); }
  int requests() const { return server_.requests(); }
  int posts() const { return posts_.load(); }
  // An experiment that is already there, in the given state (for list, stop, delete).
  std::string add(const std::string& state) {
    std::lock_guard lock(mutex_);
    return add_locked(state, json::object(), "");
  }
  void set_policy_body(std::string body) {
    std::lock_guard lock(mutex_);
    policy_body_ = std::move(body);
  }
  // The X-Policy-Signature answered instead of the body's own ("": none; nullopt: the body's).
  void set_signature(std::optional<std::string> line) {
    std::lock_guard lock(mutex_);
    signature_override_ = std::move(line);
  }

 private:
  struct Experiment {
    json record;
    std::size_t step = 0;  // position in the script
    bool scripted = false;
    std::string body;  // the submitted body, canonical
  };

  std::string add_locked(const std::string& state, const json& config, const std::string& sid) {
    char id[32];
    std::snprintf(id, sizeof id, "exp-%012x", static_cast<unsigned>(order_.size() + 1));
    Experiment e;
    e.record = {{"id", id},
                {"name", "experiment " + std::to_string(order_.size() + 1)},
                {"state", state},
                {"phase", state == "PENDING" ? "training" : "done"},
                {"progress",
                 {{"batches_done", 0},
                  {"batches_total", 2},
                  {"phase_episodes_done", 0},
                  {"phase_episodes_total", 0}}},
                {"attempts", 0},
                {"max_attempts", 3},
                {"learner_id", ""},
                {"error", ""},
                {"created_at", "2026-12-15T10:00:00Z"},
                {"started_at", nullptr},
                {"finished_at", nullptr},
                {"submission_id", sid},
                {"config", config}};
    experiments_[id] = std::move(e);
    order_.push_back(id);
    return id;
  }

  void advance(Experiment& e) {
    json& r = e.record;
    json& p = r["progress"];
    const auto running = [&](const char* phase) {
      r["state"] = "RUNNING", r["phase"] = phase, r["attempts"] = 1, r["learner_id"] = "learner-a";
    };
    switch (e.step) {
      case 0:
        break;  // PENDING
      case 1:
      case 2:
      case 3:
        running("training");
        p["batches_done"] = e.step - 1;
        break;
      case 4:
        running("tuning");
        p["batches_done"] = 2, p["phase_episodes_total"] = 8, p["phase_episodes_done"] = 4;
        break;
      case 5:
        running("evaluation");
        p["phase_episodes_total"] = 12, p["phase_episodes_done"] = 6;
        break;
      default:
        r["state"] = "SUCCEEDED", r["phase"] = "done", r["finished_at"] = "2026-12-15T10:01:00Z";
    }
    ++e.step;
  }

  void routes(httplib::Server& s) {
    s.Post("/api/v1/experiments", [this](const httplib::Request& req, httplib::Response& res) {
      ++posts_;
      if (req.get_header_value("Content-Type") != "application/json")
        return answer_error(res, 415, "INVALID_PARAMETER_VALUE", "content type");
      const auto body = json::parse(req.body, nullptr, false);
      if (!body.is_object() || !body.contains("config") || !body["config"].is_object())
        return answer_error(res, 400, "MALFORMED_REQUEST", "config must be an object");
      std::lock_guard lock(mutex_);
      const std::string sid = body.value("submission_id", "");
      const std::string canonical = body.dump();
      for (auto& [id, e] : experiments_)
        if (!sid.empty() && e.record["submission_id"] == sid) {
          if (e.body != canonical)
            return answer_error(res, 409, "RESOURCE_CONFLICT",
                                "submission_id '" + sid + "' was used with another body");
          res.status = 200;
          res.set_content(e.record.dump(), "application/json");
          return;
        }
      const std::string id = add_locked("PENDING", body["config"], sid);
      Experiment& e = experiments_[id];
      e.scripted = true, e.body = canonical;
      if (body.contains("name")) e.record["name"] = body["name"];
      if (body.contains("max_attempts")) e.record["max_attempts"] = body["max_attempts"];
      res.status = 201;
      res.set_header("Location", "/api/v1/experiments/" + id);
      res.set_content(e.record.dump(), "application/json");
    });
    // Pages of at most two, to make every listing cross pages.
    s.Get("/api/v1/experiments", [this](const httplib::Request& req, httplib::Response& res) {
      std::lock_guard lock(mutex_);
      std::size_t start = 0;
      if (req.has_param("page_token")) {
        const std::string t = req.get_param_value("page_token");
        if (t.rfind("tok/", 0) != 0)
          return answer_error(res, 400, "INVALID_PARAMETER_VALUE", "page_token is not one of ours");
        start = std::stoul(t.substr(4));
      }
      const std::size_t max =
          req.has_param("max_results") ? std::stoul(req.get_param_value("max_results")) : 100;
      const std::string state = req.get_param_value("state");
      json page = json::array();
      std::size_t i = start;
      for (; i < order_.size() && page.size() < std::min<std::size_t>(max, 2); ++i)
        if (state.empty() || experiments_[order_[i]].record["state"] == state)
          page.push_back(experiments_[order_[i]].record);
      json answer = {{"experiments", page}};
      if (i < order_.size()) answer["next_page_token"] = "tok/" + std::to_string(i);
      res.set_content(answer.dump(), "application/json");
    });
    s.Get(R"(/api/v1/experiments/([^/]+))", [this](const httplib::Request& req,
                                                   httplib::Response& res) {
      std::lock_guard lock(mutex_);
      auto it = experiments_.find(req.matches[1]);
      if (it == experiments_.end())
        return answer_error(res, 404, "RESOURCE_DOES_NOT_EXIST",
                            "experiment '" + std::string(req.matches[1]) + "' does not exist");
      if (it->second.scripted) advance(it->second);
      res.set_content(it->second.record.dump(), "application/json");
    });
    // The learning curve, one batch per page.
    s.Get(R"(/api/v1/experiments/([^/]+)/batches)",
          [](const httplib::Request& req, httplib::Response& res) {
            const int batch = req.has_param("page_token") ? 1 : 0;
            json row = {{"batch", batch},
                        {"report",
                         {{"batch", batch},
                          {"summary", summary(2, batch, batch - 1.0)},
                          {"lspi_iterations", 3 + batch},
                          {"weight_change", json::array({2.0, 0.5 / (batch + 1)})},
                          {"samples", 30 + batch},
                          {"policy_version", batch + 1}}}};
            json answer = {{"batches", json::array({row})}};
            if (batch == 0) answer["next_page_token"] = "b1";
            res.set_content(answer.dump(), "application/json");
          });
    s.Get(R"(/api/v1/experiments/([^/]+)/evaluations)", [](const httplib::Request&,
                                                           httplib::Response& res) {
      res.set_content(json{{"evaluations", {{{"attempt", 1}, {"results", results_json()}}}}}.dump(),
                      "application/json");
    });
    s.Get(R"(/api/v1/experiments/([^/]+)/policies/(latest|\d+))",
          [this](const httplib::Request&, httplib::Response& res) {
            std::lock_guard lock(mutex_);
            res.set_header("ETag", "\"sha256-abc\"");
            const std::string line = signature_override_
                                         ? *signature_override_
                                         : fake_signing_key().signature_line(policy_body_);
            if (!line.empty()) res.set_header("X-Policy-Signature", line);
            res.set_content(policy_body_, "application/json");
          });
    s.Post(R"(/api/v1/experiments/([^/]+)/stop)",
           [this](const httplib::Request& req, httplib::Response& res) {
             std::lock_guard lock(mutex_);
             auto it = experiments_.find(req.matches[1]);
             if (it == experiments_.end())
               return answer_error(res, 404, "RESOURCE_DOES_NOT_EXIST", "no such experiment");
             json& r = it->second.record;
             if (r["state"] != "PENDING" && r["state"] != "RUNNING")
               return answer_error(res, 409, "INVALID_STATE",
                                   "experiment is " + r["state"].get<std::string>());
             r["state"] = "STOPPED";
             res.set_content(r.dump(), "application/json");
           });
    s.Delete(R"(/api/v1/experiments/([^/]+))", [this](const httplib::Request& req,
                                                      httplib::Response& res) {
      std::lock_guard lock(mutex_);
      auto it = experiments_.find(req.matches[1]);
      if (it == experiments_.end())
        return answer_error(res, 404, "RESOURCE_DOES_NOT_EXIST", "no such experiment");
      if (it->second.record["state"] == "RUNNING" || it->second.record["state"] == "PENDING")
        return answer_error(res, 409, "INVALID_STATE", "experiment is not finished: stop it first");
      experiments_.erase(it);
      res.status = 204;
    });
  }

  std::mutex mutex_;
  std::string policy_body_ = valid_policy_text(2);
  std::optional<std::string> signature_override_;
  std::map<std::string, Experiment> experiments_;
  std::vector<std::string> order_;
  std::atomic<int> posts_{0};
  TestServer server_;  // last: its thread starts after the state above exists
};

// ---- the client room

TEST(ApiUrl, AcceptsHostPortFormsAndRefusesTheRest) {
  for (const char* good : {"http://127.0.0.1:8080", "http://localhost", "https://api.example.org/",
                           "http://[::1]:9000", "HTTP://host:1", "http://h:65535"}) {
    auto u = parse_api_url(good, "--api");
    EXPECT_TRUE(u) << good << ": " << u.error();
  }
  EXPECT_EQ(parse_api_url("http://localhost", "--api")->port, 80);
  EXPECT_EQ(parse_api_url("http://[::1]:9000/", "--api")->text(), "http://[::1]:9000");
  for (const char* bad : {"",
                          "127.0.0.1:8080",
                          "ftp://h",
                          "http://",
                          "http://:80",
                          "http://h:0",
                          "http://h:65536",
                          "http://h:99999999999",
                          "http://h:8o",
                          "http://h:",
                          "http://h/api/v1",
                          "http://h?x=1",
                          "http://u@h",
                          "http://h h",
                          "http://h\n",
                          "http://[::1",
                          "http://[]:80",
                          "http://[zz]:80",
                          "http://h_x",
                          "file:///etc/passwd",
                          "http://h#f"}) {
    auto u = parse_api_url(bad, "--api");
    ASSERT_FALSE(u) << bad;
    EXPECT_NE(u.error().find("--api must be a URL"), std::string::npos) << u.error();
  }
  EXPECT_FALSE(parse_api_url(std::string(3000, 'a'), "--api"));
}

TEST(ApiClient, ErrorBodiesBecomeCodeAndMessageWithTheirKind) {
  TestServer server([](httplib::Server& s) {
    s.Get("/api/v1/e400", [](const httplib::Request&, httplib::Response& res) {
      answer_error(res, 400, "INVALID_PARAMETER_VALUE", "max_results must be between 1 and 1000");
    });
    s.Get("/api/v1/e404", [](const httplib::Request&, httplib::Response& res) {
      answer_error(res, 404, "RESOURCE_DOES_NOT_EXIST", "experiment 'x' does not exist");
    });
    s.Get("/api/v1/e409", [](const httplib::Request&, httplib::Response& res) {
      answer_error(res, 409, "RESOURCE_CONFLICT", "submission_id 's' was used with another body");
    });
    s.Get("/api/v1/e503", [](const httplib::Request&, httplib::Response& res) {
      res.set_header("Retry-After", "2");
      answer_error(res, 503, "TEMPORARILY_UNAVAILABLE", "queue full");
    });
    s.Get("/api/v1/e500text", [](const httplib::Request&, httplib::Response& res) {
      res.status = 500;
      res.set_content("<html>oops</html>", "text/html");
    });
    s.Get("/api/v1/escape", [](const httplib::Request&, httplib::Response& res) {
      answer_error(res, 400, "INVALID_PARAMETER_VALUE", "bad \x1b[2J\x1b]0;owned\x07 name");
    });
    s.Get("/api/v1/badcode", [](const httplib::Request&, httplib::Response& res) {
      answer_error(res, 400, "\x1b[31mred", "x");
    });
  });
  ApiClient client = client_for(server.url());
  struct Case {
    const char* path;
    ErrorKind kind;
    std::string text;
  };
  for (const Case& c : std::vector<Case>{
           {"/e400", ErrorKind::kInvalidArgument,
            "INVALID_PARAMETER_VALUE: max_results must be between 1 and 1000"},
           {"/e404", ErrorKind::kNotFound,
            "RESOURCE_DOES_NOT_EXIST: experiment 'x' does not exist"},
           {"/e409", ErrorKind::kConflict,
            "RESOURCE_CONFLICT: submission_id 's' was used with another body"},
           {"/e503", ErrorKind::kUnavailable,
            "TEMPORARILY_UNAVAILABLE: queue full (retry after 2 s)"},
           {"/e500text", ErrorKind::kInternal, "HTTP 500 '<html>oops</html>'"},
           {"/nothing-here", ErrorKind::kNotFound, "HTTP 404"},
       }) {
    auto r = client.get_json(c.path);
    ASSERT_FALSE(r) << c.path;
    EXPECT_EQ(r.kind(), c.kind) << c.path << ": " << r.error();
    EXPECT_NE(r.error().find(c.text), std::string::npos) << c.path << ": " << r.error();
  }
  // Terminal escapes from the server never reach the terminal.
  auto e = client.get_json("/escape");
  ASSERT_FALSE(e);
  EXPECT_EQ(e.error().find('\x1b'), std::string::npos) << e.error();
  EXPECT_EQ(e.error().find('\x07'), std::string::npos) << e.error();
  EXPECT_NE(e.error().find("INVALID_PARAMETER_VALUE: bad ?[2J"), std::string::npos) << e.error();
  auto b = client.get_json("/badcode");
  ASSERT_FALSE(b);
  EXPECT_EQ(b.error().find('\x1b'), std::string::npos) << b.error();
  EXPECT_NE(b.error().find("HTTP 400"), std::string::npos) << b.error();
}

TEST(ApiClient, RefusedConnectionNamesTheUrl) {
  std::string url;
  {
    url = TestServer([](httplib::Server&) {}).url();
  }  // a port nobody listens on any more
  ApiClient client = client_for(url);
  auto r = client.get_json("/experiments");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.kind(), ErrorKind::kUnavailable);
  EXPECT_NE(r.error().find("cannot connect to the API at " + url), std::string::npos) << r.error();
}

TEST(ApiClient, NonJsonAnswerIsAnError) {
  TestServer server([](httplib::Server& s) {
    s.Get("/api/v1/experiments/exp-1", [](const httplib::Request&, httplib::Response& res) {
      res.set_content("<html><body>a proxy's login page</body></html>", "text/html");
    });
  });
  ApiClient client = client_for(server.url());
  auto r = client.get_json("/experiments/exp-1");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.kind(), ErrorKind::kInternal);
  EXPECT_NE(r.error().find("not JSON (content type 'text/html')"), std::string::npos) << r.error();
}

TEST(ApiClient, HugeAnswersAreRefusedWithOrWithoutALength) {
  constexpr std::size_t kLimit = 1 << 20;
  TestServer server([](httplib::Server& s) {
    s.Get("/api/v1/sized", [](const httplib::Request&, httplib::Response& res) {
      res.set_content(std::string(2 * kLimit, 'x'), "application/json");
    });
    // Chunked: no Content-Length, an endless stream.
    s.Get("/api/v1/endless", [](const httplib::Request&, httplib::Response& res) {
      res.set_chunked_content_provider("application/json",
                                       [](std::size_t, httplib::DataSink& sink) {
                                         static const std::string chunk(64 << 10, ' ');
                                         return sink.write(chunk.data(), chunk.size());
                                       });
    });
    s.Get("/api/v1/fits", [](const httplib::Request&, httplib::Response& res) {
      res.set_content(json{{"x", std::string(kLimit / 2, 'a')}}.dump(), "application/json");
    });
  });
  ClientOptions small;
  small.max_answer_bytes = kLimit;
  ApiClient client = client_for(server.url(), small);
  for (const char* path : {"/sized", "/endless"}) {
    auto r = client.get_json(path);
    ASSERT_FALSE(r) << path;
    EXPECT_NE(r.error().find("larger than 1048576 bytes"), std::string::npos) << r.error();
  }
  EXPECT_TRUE(client.get_json("/fits"));
  // The default bound (64 MiB) holds against the endless stream too.
  ApiClient defaults = client_for(server.url());
  auto r = defaults.get_json("/endless");
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().find("larger than 67108864 bytes"), std::string::npos) << r.error();
}

TEST(ApiClient, StalledAnswerEndsAtTheReadTimeout) {
  std::atomic<bool> release{false};
  TestServer server([&](httplib::Server& s) {
    s.Get("/api/v1/slow", [&](const httplib::Request&, httplib::Response& res) {
      while (!release) std::this_thread::sleep_for(std::chrono::milliseconds(5));
      res.set_content("{}", "application/json");
    });
  });
  ClientOptions quick;
  quick.read_timeout_s = 0.2;
  ApiClient client = client_for(server.url(), quick);
  auto r = client.get_json("/slow");
  release = true;
  ASSERT_FALSE(r);
  EXPECT_EQ(r.kind(), ErrorKind::kUnavailable);
  EXPECT_NE(r.error().find("no complete answer"), std::string::npos) << r.error();
  // A plain server that is slow is not sent to https:// (its port answers no TLS handshake).
  EXPECT_EQ(r.error().find("https"), std::string::npos) << r.error();
}

// A listener on 127.0.0.1 that closes every connection it accepts without a byte of answer, as a
// crashed or misconfigured server does: at once, or (`read_first`) after reading what the client
// sent, so that the client's failure is a read error, not a write error or a read error by timing.
class ClosingListener {
 public:
  explicit ClosingListener(bool read_first = false) {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t n = sizeof a;
    if (fd_ < 0 || ::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 ||
        ::listen(fd_, 8) != 0 || ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &n) != 0)
      return;
    port_ = ntohs(a.sin_port);
    thread_ = std::thread([this, read_first] {
      for (int c; (c = ::accept(fd_, nullptr, nullptr)) >= 0;) {
        ++accepted_;
        char request[4096];
        if (read_first) (void)::recv(c, request, sizeof request, 0);
        ::close(c);
      }
    });
  }
  ~ClosingListener() {
    ::shutdown(fd_, SHUT_RDWR);  // ends the blocked accept
    if (thread_.joinable()) thread_.join();
    ::close(fd_);
  }
  int port() const { return port_; }
  int accepted() const { return accepted_; }

 private:
  int fd_ = -1, port_ = 0;
  std::atomic<int> accepted_{0};
  std::thread thread_;
};

TEST(ApiClient, AConnectionClosedWithoutAnAnswerIsNotSentToHttps) {
  ClosingListener listener(/*read_first=*/true);
  ASSERT_GT(listener.port(), 0);
  ApiClient client = client_for("http://127.0.0.1:" + std::to_string(listener.port()));
  auto r = client.get_json("/experiments");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.kind(), ErrorKind::kUnavailable);
  EXPECT_NE(r.error().find("no complete answer"), std::string::npos) << r.error();
  EXPECT_EQ(r.error().find("https"), std::string::npos) << r.error();
  // The request and the TLS probe both reached the port.
  EXPECT_GE(listener.accepted(), 2);
}

TEST(ApiClient, PagesAreFollowedInOrderWithoutDuplicates) {
  FakeApi api;
  std::vector<std::string> ids;
  for (int i = 0; i < 5; ++i) ids.push_back(api.add(i % 2 ? "SUCCEEDED" : "FAILED"));
  ApiClient client = client_for(api.url());
  auto all = client.get_all_pages("/experiments", "", "experiments", SIZE_MAX, 1000);
  ASSERT_TRUE(all) << all.error();
  ASSERT_EQ(all->size(), 5u);
  for (std::size_t i = 0; i < ids.size(); ++i) EXPECT_EQ((*all)[i]["id"], ids[i]);
  EXPECT_EQ(api.requests(), 3);  // pages of two
  auto three = client.get_all_pages("/experiments", "", "experiments", 3, 1000);
  ASSERT_TRUE(three);
  EXPECT_EQ(three->size(), 3u);
  auto failed = client.get_all_pages("/experiments", "state=FAILED", "experiments", SIZE_MAX, 1000);
  ASSERT_TRUE(failed);
  EXPECT_EQ(failed->size(), 3u);
}

TEST(ApiClient, ServerThatNeverEndsPaginationIsRefused) {
  TestServer server([](httplib::Server& s) {
    s.Get("/api/v1/experiments", [](const httplib::Request&, httplib::Response& res) {
      res.set_content(R"({"experiments": [{"id": "exp-1"}], "next_page_token": "same"})",
                      "application/json");
    });
    s.Get("/api/v1/other", [](const httplib::Request&, httplib::Response& res) {
      res.set_content(R"({"experiments": {"not": "an array"}})", "application/json");
    });
  });
  ApiClient client = client_for(server.url());
  auto r = client.get_all_pages("/experiments", "", "experiments", SIZE_MAX, 1000);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().find("repeated a next_page_token"), std::string::npos) << r.error();
  auto o = client.get_all_pages("/other", "", "experiments", SIZE_MAX, 1000);
  ASSERT_FALSE(o);
  EXPECT_NE(o.error().find("no array 'experiments'"), std::string::npos) << o.error();
}

// ---- the tables

std::vector<std::string> block_after(const std::string& text, const std::string& title) {
  std::vector<std::string> lines;
  std::istringstream in(text.substr(text.find(title)));
  std::string line;
  std::getline(in, line);  // the title
  while (std::getline(in, line) && !line.empty()) lines.push_back(line);
  return lines;
}

TEST(ResultsTables, ColumnsAlignOnTheirFinalCells) {
  std::ostringstream out;
  activesense::cli::print_results(out, results_json());
  const std::string text = out.str();
  const auto table = block_after(text, "Table 1");
  ASSERT_EQ(table.size(), 4u) << text;  // header + learned + 2 baselines
  // The last column is right-aligned: every line of the table ends in the same column, and the
  // "±" (two bytes, one character) does not shift it.
  for (const auto& line : table)
    EXPECT_EQ(activesense::cli::display_width(line), activesense::cli::display_width(table[0]))
        << text;
  EXPECT_EQ(table[1].rfind("  learned ", 0), 0u) << text;
  EXPECT_NE(text.find("0.750 ± 0.125"), std::string::npos) << text;
  EXPECT_NE(text.find("2.25 ± 1.50"), std::string::npos) << text;
  const auto paired = block_after(text, "paired differences");
  ASSERT_EQ(paired.size(), 2u) << text;
  EXPECT_NE(paired[1].find("[0.50, 7.00]"), std::string::npos) << text;
  const auto tuning = block_after(text, "tuning of the baselines");
  ASSERT_EQ(tuning.size(), 2u) << text;
  EXPECT_NE(tuning[1].find("goal_bearing_entropy_threshold=1"), std::string::npos) << text;
}

TEST(ResultsTables, PairedRowsShowLostBallsAndPValues) {
  // A row as paired_comparison_to_json writes it (evaluate prints its own with the same function).
  const json paired = {
      {{"a", "learned"},
       {"b", "pointing"},
       {"episodes", 6},
       {"return_difference",
        {{"test", "paired t"}, {"mean", 1.5}, {"ci95", {0.25, 2.75}}, {"p", 0.0123}}},
       {"goals", {{"a", 2}, {"b", 1}, {"a_only", 2}, {"b_only", 1}, {"mcnemar_p", 1.0}}},
       {"lost_balls", {{"a", 1}, {"b", 3}, {"a_only", 1}, {"b_only", 3}, {"mcnemar_p", 0.625}}}}};
  std::ostringstream out;
  activesense::cli::print_paired(out, paired);
  const auto rows = block_after(out.str(), "paired differences");
  ASSERT_EQ(rows.size(), 2u) << out.str();
  for (const char* cell : {"[0.25, 2.75]", "0.0123", "2/1", "1/3", "0.625"})
    EXPECT_NE(rows[1].find(cell), std::string::npos) << cell << "\n" << out.str();
  // A row from before lost balls were paired shows dashes there, not an exception.
  std::ostringstream old;
  activesense::cli::print_paired(old, {{{"a", "x"}, {"b", "y"}, {"goals", {{"a_only", 1}}}}});
  EXPECT_NE(old.str().find("-"), std::string::npos);
}

TEST(ResultsTables, MissingAndMistypedFieldsShowAsDashes) {
  std::ostringstream out;
  const json hostile = {{"evaluation", {{{"policy", 7}, {"summary", "no"}}, 3, nullptr}},
                        {"paired", {{{"a", "x"}, {"return_difference", {{"ci95", "bad"}}}}}},
                        {"tuning", {{{"best", 99}, {"points", 5}}}}};
  activesense::cli::print_results(out, hostile);
  EXPECT_NE(out.str().find("Table 1"), std::string::npos);
  EXPECT_TRUE(activesense::cli::evaluation_results(json("text")).is_null());
  EXPECT_TRUE(activesense::cli::evaluation_results(json{{"evaluations", json::array()}}).is_null());
  EXPECT_EQ(activesense::cli::evaluation_results(
                json{{"evaluations", {{{"results_json", results_json().dump()}}}}}),
            results_json());
}

// ---- the commands, as the real binary

struct CliRun {
  int code;
  std::string out, err;
};

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  return std::string((std::istreambuf_iterator<char>(in)), {});
}

CliRun cli(const std::string& args, const std::string& env = "") {
  static int n = 0;
  const std::string err =
      testing::TempDir() + "/cli_api_err_" + std::to_string(getpid()) + "_" + std::to_string(n++);
  const std::string cmd = env + " " ACTIVESENSE_CLI " " + args + " 2>'" + err + "'";
  FILE* p = popen(cmd.c_str(), "r");
  std::string out;
  std::array<char, 4096> buf{};
  while (std::size_t k = fread(buf.data(), 1, buf.size(), p)) out.append(buf.data(), k);
  const int status = pclose(p);
  CliRun r{WEXITSTATUS(status), out, slurp(err)};
  std::filesystem::remove(err);
  return r;
}

std::string write_file(const std::string& name, const std::string& text) {
  const std::string path = testing::TempDir() + "/" + name;
  std::ofstream(path) << text;
  return path;
}

// A server that closes every connection unanswered: an error naming the API, never death by SIGPIPE
// (exit 141 and no word): over https:// OpenSSL writes with write(), which raised it every time
// before, and the TLS probe after a plain request raised it in 8 of 40 runs.
TEST(CliCommands, AServerThatClosesEveryConnectionIsAnErrorNotASignal) {
  ClosingListener listener;
  ASSERT_GT(listener.port(), 0);
  const std::string where = "127.0.0.1:" + std::to_string(listener.port());
  for (const std::string scheme : {"http", "https"})
    for (int run = 0; run < 5; ++run) {
      const CliRun r = cli("list --api " + scheme + "://" + where + " --token as_test");
      EXPECT_EQ(r.code, 1) << scheme << ": " << r.err;
      EXPECT_NE(r.err.find(where), std::string::npos) << scheme << ": " << r.err;
      EXPECT_EQ(r.err.find("use https://"), std::string::npos) << r.err;
    }
}

constexpr const char* kConfig = R"({"name": "cli", "training": {"max_batches": 2}})";

TEST(CliCommands, SubmitWaitFollowsEveryPhaseThenPrintsTheTables) {
  FakeApi api;
  const std::string config = write_file("submit.json", kConfig);
  const CliRun r =
      cli("submit " + config + " --wait --poll-s 0.01 --name first --api " + api.url());
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  EXPECT_EQ(r.out.rfind("exp-000000000001\n", 0), 0u) << r.out;  // the id first, for scripts
  for (const char* phase : {"pending", "training", "tuning", "evaluation"})
    EXPECT_NE(r.err.find(std::string("exp-000000000001 ") + phase), std::string::npos)
        << phase << "\n"
        << r.err;
  EXPECT_NE(r.err.find("RUNNING, attempt 1 on learner-a"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("SUCCEEDED"), std::string::npos) << r.err;
  for (const char* part : {"learning curve", "Table 1", "paired differences", "tuning of the"})
    EXPECT_NE(r.out.find(part), std::string::npos) << part << "\n" << r.out;
  // Both pages of the learning curve; the last ‖Δw‖ of each batch's LSPI trace.
  const auto curve = block_after(r.out, "learning curve");
  ASSERT_EQ(curve.size(), 3u) << r.out;
  EXPECT_NE(curve[1].find(" 0.5 "), std::string::npos) << r.out;
  EXPECT_NE(curve[2].find(" 0.25 "), std::string::npos) << r.out;
}

TEST(CliCommands, SubmitChecksTheConfigurationBeforeAnyRequest) {
  FakeApi api;
  const std::string bad = write_file("bad.json", R"({"training": {"max_batches": 0}})");
  const std::string unknown = write_file("unknown.json", R"({"trainnig": {}})");
  const std::string notjson = write_file("notjson.json", "{");
  for (const std::string& args : std::vector<std::string>{
           "submit " + bad, "submit " + unknown, "submit " + notjson,
           std::string("submit /nonexistent.json"), std::string("submit"),
           "submit " + bad + " " + bad, "submit " + bad + " --max-attempts 0",
           "submit " + write_file("ok.json", kConfig) + " --max-attempts 101",
           "submit " + write_file("ok.json", kConfig) + " --max-attempts nan",
           "submit " + write_file("ok.json", kConfig) + " --submission-id ../x",
           "submit " + write_file("ok.json", kConfig) + " --name ''",
           // The API's limit on a label (200 bytes), refused here before any request.
           "submit " + write_file("ok.json", kConfig) + " --name " + std::string(201, 'n'),
           "submit " + write_file("ok.json", kConfig) + " --poll-s inf",
           "submit " + write_file("ok.json", kConfig) + " --bogus",
           "submit " + write_file("ok.json", kConfig) + " -x"}) {
    const CliRun r = cli(args + " --api " + api.url());
    EXPECT_EQ(r.code, 2) << args << ": " << r.err;
    EXPECT_EQ(r.err.rfind("activesense submit: ", 0), 0u) << args << ": " << r.err;
  }
  EXPECT_EQ(api.requests(), 0);
}

TEST(CliCommands, SameSubmissionIdIsIdempotentAndAnotherBodyConflicts) {
  FakeApi api;
  const std::string config = write_file("idem.json", kConfig);
  const CliRun a = cli("submit " + config + " --submission-id sub-1 --api " + api.url());
  const CliRun b = cli("submit " + config + " --submission-id sub-1 --api " + api.url());
  ASSERT_EQ(a.code, 0) << a.err;
  ASSERT_EQ(b.code, 0) << b.err;
  EXPECT_EQ(a.out, b.out);
  EXPECT_NE(b.err.find("already submitted"), std::string::npos) << b.err;
  const std::string other = write_file("idem2.json", R"({"name": "other"})");
  const CliRun c = cli("submit " + other + " --submission-id sub-1 --api " + api.url());
  EXPECT_EQ(c.code, 1);
  EXPECT_EQ(c.err,
            "activesense: RESOURCE_CONFLICT: submission_id 'sub-1' was used with another body\n");
  // Without --submission-id each call is its own experiment.
  const CliRun d = cli("submit " + config + " --api " + api.url());
  ASSERT_EQ(d.code, 0);
  EXPECT_NE(d.out, a.out);
}

TEST(CliCommands, SubmitRetriesA503WithTheSameSubmissionId) {
  std::mutex m;
  std::vector<std::string> sids;
  TestServer server([&](httplib::Server& s) {
    s.Post("/api/v1/experiments", [&](const httplib::Request& req, httplib::Response& res) {
      std::lock_guard lock(m);
      sids.push_back(json::parse(req.body)["submission_id"].get<std::string>());
      if (sids.size() == 1) {
        res.set_header("Retry-After", "1");
        return answer_error(res, 503, "TEMPORARILY_UNAVAILABLE", "queue full");
      }
      res.status = 201;
      res.set_content(R"({"id": "exp-0000000000aa", "state": "PENDING"})", "application/json");
    });
  });
  const std::string config = write_file("retry.json", kConfig);
  const CliRun r = cli("submit " + config + " --api " + server.url());
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.out, "exp-0000000000aa\n");
  std::lock_guard lock(m);
  ASSERT_EQ(sids.size(), 2u);
  EXPECT_EQ(sids[0], sids[1]);  // the retry is the same submission, so it cannot make a second
  EXPECT_EQ(sids[0].rfind("cli-", 0), 0u);
}

TEST(CliCommands, AnIdFromTheServerIsCheckedBeforeItIsUsed) {
  TestServer server([](httplib::Server& s) {
    s.Post("/api/v1/experiments", [](const httplib::Request&, httplib::Response& res) {
      res.status = 201;
      res.set_content(R"({"id": "../../admin", "state": "PENDING"})", "application/json");
    });
  });
  const CliRun r =
      cli("submit " + write_file("hostile.json", kConfig) + " --wait --api " + server.url());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("the API's experiment id must start with a letter or a digit"),
            std::string::npos)
      << r.err;
  EXPECT_EQ(server.requests(), 1);  // no GET of ../../admin followed
}

TEST(CliCommands, WaitEndsOnAnAnswerWithoutAKnownState) {
  TestServer server([](httplib::Server& s) {
    s.Post("/api/v1/experiments", [](const httplib::Request&, httplib::Response& res) {
      res.status = 201;
      res.set_content(R"({"id": "exp-0000000000bb", "state": "PENDING"})", "application/json");
    });
    s.Get("/api/v1/experiments/exp-0000000000bb", [](const httplib::Request&,
                                                     httplib::Response& res) {
      res.set_content(R"({"id": "exp-0000000000bb", "state": "DANCING"})", "application/json");
    });
  });
  const CliRun r =
      cli("submit " + write_file("dance.json", kConfig) + " --wait --api " + server.url());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("has no known state (got 'DANCING')"), std::string::npos) << r.err;
}

TEST(CliCommands, HostileIdsAndBadFlagsNeverReachTheServer) {
  FakeApi api;
  for (const std::string& args : std::vector<std::string>{"status ../../etc/passwd",
                                                          "status ''",
                                                          "status .hidden",
                                                          "status 'a/b'",
                                                          "status 'a?b'",
                                                          "status " + std::string(65, 'a'),
                                                          "status",
                                                          "status a b",
                                                          "results ../x",
                                                          "stop '%2e%2e'",
                                                          "delete ..",
                                                          "policy ../x -o /tmp/x",
                                                          "policy exp-1",
                                                          "policy exp-1 -o /tmp/x --version -1",
                                                          "policy exp-1 -o /tmp/x --version abc",
                                                          "policy exp-1 -o /tmp/x --version 0",
                                                          "list --state PENDING --state RUNNING",
                                                          "list --max-results 5 --max-results=6",
                                                          "policy exp-1 -o /nonexistent-dir/x",
                                                          "policy exp-1 -o " + testing::TempDir(),
                                                          "list --state DONE",
                                                          "list --max-results 0",
                                                          "list --max-results 1e99",
                                                          "list extra",
                                                          "status exp-1 --bogus",
                                                          "stop exp-1 --json"}) {
    const CliRun r = cli(args + " --api " + api.url());
    EXPECT_EQ(r.code, 2) << args << ": " << r.err;
    EXPECT_FALSE(r.err.empty()) << args;
  }
  for (const char* url : {"http://h/x", "''", "http://127.0.0.1:0", "'http://h:80 x'"}) {
    const CliRun r = cli(std::string("list --api ") + url);
    EXPECT_EQ(r.code, 2) << url << ": " << r.err;
    EXPECT_NE(r.err.find("--api must be a URL"), std::string::npos) << r.err;
  }
  const CliRun env = cli("list", "ACTIVESENSE_API='not a url'");
  EXPECT_EQ(env.code, 2);
  EXPECT_NE(env.err.find("ACTIVESENSE_API must be a URL"), std::string::npos) << env.err;
  EXPECT_EQ(api.requests(), 0);
}

TEST(CliCommands, ApiErrorsArePrintedWithTheirCodeAndExit1) {
  FakeApi api;
  const CliRun r = cli("status exp-00000000ffff --api " + api.url());
  EXPECT_EQ(r.code, 1);
  EXPECT_EQ(r.err,
            "activesense: RESOURCE_DOES_NOT_EXIST: experiment 'exp-00000000ffff' does not exist\n");
  std::string refused;
  {
    refused = TestServer([](httplib::Server&) {}).url();
  }
  const CliRun c = cli("list", "ACTIVESENSE_API=" + refused);
  EXPECT_EQ(c.code, 1);
  EXPECT_NE(c.err.find("cannot connect to the API at " + refused), std::string::npos) << c.err;
}

TEST(CliCommands, ListFollowsPagesAndFilters) {
  FakeApi api;
  for (int i = 0; i < 5; ++i) api.add(i == 2 ? "RUNNING" : "SUCCEEDED");
  const CliRun all = cli("list --api " + api.url());
  ASSERT_EQ(all.code, 0) << all.err;
  for (int i = 1; i <= 5; ++i) {
    char id[32];
    std::snprintf(id, sizeof id, "exp-%012x", i);
    EXPECT_NE(all.out.find(id), std::string::npos) << id << "\n" << all.out;
  }
  const CliRun running = cli("list --state running --json --api " + api.url());
  ASSERT_EQ(running.code, 0) << running.err;
  const auto j = json::parse(running.out);
  ASSERT_EQ(j.size(), 1u);
  EXPECT_EQ(j[0]["state"], "RUNNING");
  const CliRun two = cli("list --max-results 3 --json --api " + api.url());
  EXPECT_EQ(json::parse(two.out).size(), 3u);
}

TEST(CliCommands, StopAndDeleteFollowTheApisStates) {
  FakeApi api;
  const std::string running = api.add("RUNNING");
  const std::string done = api.add("SUCCEEDED");
  const CliRun d = cli("delete " + running + " --api " + api.url());
  EXPECT_EQ(d.code, 1);
  EXPECT_EQ(d.err, "activesense: INVALID_STATE: experiment is not finished: stop it first\n");
  const CliRun s = cli("stop " + running + " --api " + api.url());
  EXPECT_EQ(s.code, 0) << s.err;
  EXPECT_EQ(s.out, "experiment " + running + ": STOPPED\n");
  const CliRun again = cli("stop " + done + " --api " + api.url());
  EXPECT_EQ(again.code, 1);
  EXPECT_EQ(again.err, "activesense: INVALID_STATE: experiment is SUCCEEDED\n");
  EXPECT_EQ(cli("delete " + done + " --api " + api.url()).code, 0);
  EXPECT_EQ(cli("status " + done + " --api " + api.url()).code, 1);
}

TEST(CliCommands, PolicyIsWrittenAtomicallyAndOnlyWhenItIsAPolicy) {
  FakeApi api;
  const std::string out = testing::TempDir() + "/downloaded_policy.json";
  std::filesystem::remove(out);
  const std::string key = " --public-key " + fake_public_key_file();
  const CliRun r =
      cli("policy exp-000000000001 --version 2 -o " + out + " --api " + api.url() + key);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("policy version 2"), std::string::npos) << r.err;
  auto read = activesense::read_signed_policy_file(out, fake_signing_key().public_key());
  ASSERT_TRUE(read) << read.error();
  EXPECT_EQ(read->policy_version, 2);
  const std::string written = slurp(out), written_sig = slurp(out + ".sig");
  // Without a public key nothing is asked: the answer could not be verified.
  const int before = api.requests();
  const CliRun no_key =
      cli("policy exp-000000000001 -o " + out + " --api " + api.url(), "ACTIVESENSE_PUBLIC_KEY=");
  EXPECT_EQ(no_key.code, 2);
  EXPECT_NE(no_key.err.find("no public key"), std::string::npos) << no_key.err;
  EXPECT_EQ(api.requests(), before);
  // An answer that is not a policy file, one whose signature does not verify, one of another
  // experiment and one with no signature: each leaves the pair as it was.
  const std::vector<std::pair<std::function<void()>, std::string>> bad_answers = {
      {[&] { api.set_policy_body(R"({"format": "something else"})"); },
       "not an activesense policy file"},
      {[&] {
         api.set_policy_body(valid_policy_text(3));
         api.set_signature(fake_signing_key().signature_line(valid_policy_text(4)));
       },
       "the signature is of other bytes"},
      {[&] {
         auto forged = fake_signing_key().signature_line(valid_policy_text(3));
         forged.back() = forged.back() == '0' ? '1' : '0';
         api.set_signature(forged);
       },
       "does not verify"},
      {[&] {
         api.set_signature(std::nullopt);
         auto other = json::parse(valid_policy_text(3));
         other["experiment"] = "exp-00000000000b";
         api.set_policy_body(other.dump());
       },
       "not exp-000000000001"},
      {[&] {
         api.set_policy_body(valid_policy_text(3));
         api.set_signature("");
       },
       "no X-Policy-Signature"},
  };
  for (const auto& [make, words] : bad_answers) {
    make();
    const CliRun bad = cli("policy exp-000000000001 --out " + out + " --api " + api.url() + key);
    EXPECT_EQ(bad.code, 1) << words;
    EXPECT_NE(bad.err.find(words), std::string::npos) << bad.err;
    EXPECT_EQ(slurp(out), written) << words;
    EXPECT_EQ(slurp(out + ".sig"), written_sig) << words;
  }
  // No temporary file is left behind.
  for (const auto& entry : std::filesystem::directory_iterator(testing::TempDir()))
    EXPECT_EQ(entry.path().filename().string().find(".downloaded_policy.json"), std::string::npos);
}

// pull never rolls a robot back: an older version, validly signed (a replayed answer), is refused
// and the file kept; the same version again is fine (review of #17).
TEST(CliCommands, PullRefusesAnOlderVersionThanTheFileHolds) {
  FakeApi api;
  const std::string out = testing::TempDir() + "/pulled_policy.json";
  std::filesystem::remove(out);
  std::filesystem::remove(out + ".sig");
  const std::string pull = "policy pull --experiment exp-000000000001 -o " + out + " --api " +
                           api.url() + " --public-key " + fake_public_key_file();
  api.set_policy_body(valid_policy_text(3));
  const CliRun first = cli(pull);
  ASSERT_EQ(first.code, 0) << first.err;
  const std::string written = slurp(out);
  api.set_policy_body(valid_policy_text(2));
  const CliRun older = cli(pull);
  EXPECT_EQ(older.code, 1) << older.err;
  EXPECT_NE(older.err.find("older than version 3"), std::string::npos) << older.err;
  EXPECT_EQ(slurp(out), written);
  api.set_policy_body(valid_policy_text(3));
  EXPECT_EQ(cli(pull).code, 0);
  api.set_policy_body(valid_policy_text(4));
  const CliRun newer = cli(pull);
  EXPECT_EQ(newer.code, 0) << newer.err;
  EXPECT_NE(newer.err.find("policy version 4"), std::string::npos) << newer.err;
}

TEST(CliCommands, ResultsAsTablesAndAsJson) {
  FakeApi api;
  const std::string id = api.add("SUCCEEDED");
  const CliRun t = cli("results " + id + " --api " + api.url());
  ASSERT_EQ(t.code, 0) << t.err;
  EXPECT_NE(t.out.find("Table 1"), std::string::npos) << t.out;
  const CliRun j = cli("results " + id + " --json --api " + api.url());
  ASSERT_EQ(j.code, 0) << j.err;
  const auto parsed = json::parse(j.out);
  EXPECT_EQ(parsed["batches"].size(), 2u);
  EXPECT_EQ(parsed["experiment"]["id"], id);
  ASSERT_TRUE(parsed["evaluations"].is_array()) << j.out;
  EXPECT_EQ(activesense::cli::evaluation_results(json{{"evaluations", parsed["evaluations"]}}),
            results_json());
}

TEST(CliCommands, EveryCommandHasHelp) {
  for (const char* c : {"submit", "list", "status", "results", "policy", "stop", "delete"}) {
    const CliRun r = cli(std::string(c) + " --help");
    EXPECT_EQ(r.code, 0) << c;
    EXPECT_NE(r.out.find("usage: activesense"), std::string::npos) << c;
    EXPECT_NE(r.out.find("--api URL"), std::string::npos) << c;
  }
}

}  // namespace
