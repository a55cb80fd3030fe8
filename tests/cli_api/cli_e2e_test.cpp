// The command line against the real activesense-api (its own process, a fresh database, port 0,
// DDS domains 185-194): the lifecycle of an experiment with no learner (PENDING, idempotent
// re-submission, conflict, stop, delete, 404), listing across the API's own signed page tokens,
// a --wait that outlives an API killed with SIGKILL and restarted on the same port, and the whole
// experiment on a cluster (API, a learner, two workers) followed by `submit --wait`.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <thread>

#include "policy/policy_signature.hpp"
#include "support/api_token.hpp"
#include "support/child_process.hpp"

namespace {

using activesense::testing_support::ChildProcess;
using nlohmann::json;
namespace fs = std::filesystem;

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  return std::string((std::istreambuf_iterator<char>(in)), {});
}

// activesense-api on 127.0.0.1, the port it chose read from its --port-file.
class Api {
 public:
  Api(const std::string& dir, int domain, int port = 0) : dir_(dir), port_file_(dir + "/api.port") {
    fs::remove(port_file_);
    // The CLI runs of this test (popen and ChildProcess inherit the environment) carry a write
    // token of this database; a restarted API keeps the earlier ones valid.
    token_ = activesense::testing_support::make_api_token(ACTIVESENSE_API_BINARY,
                                                          dir + "/results.sqlite", "write");
    EXPECT_FALSE(token_.empty());
    ::setenv("ACTIVESENSE_TOKEN", token_.c_str(), 1);
    process_ = std::make_unique<ChildProcess>(
        ACTIVESENSE_API_BINARY,
        std::vector<std::string>{"--listen", "127.0.0.1:" + std::to_string(port), "--port-file",
                                 port_file_, "--db", dir + "/results.sqlite", "--domain",
                                 std::to_string(domain)},
        dir + "/api.log");
    for (int i = 0; i < 1000 && port_ == 0; ++i) {
      const std::string text = slurp(port_file_);
      if (!text.empty() && text.back() == '\n') port_ = std::stoi(text);
      if (port_ == 0) std::this_thread::sleep_for(std::chrono::milliseconds(10));
      if (!process_->running()) break;
    }
    EXPECT_GT(port_, 0) << process_->log();
    // ... and verify policies with the API's public key (its key is made at the first start).
    const std::string public_key = dir + "/policy-signing.pub";
    EXPECT_EQ(std::system(("'" ACTIVESENSE_API_BINARY "' signing-key show-public --db '" + dir +
                           "/results.sqlite' > '" + public_key + "' 2>/dev/null")
                              .c_str()),
              0);
    ::setenv("ACTIVESENSE_PUBLIC_KEY", public_key.c_str(), 1);
  }
  std::string url() const { return "http://127.0.0.1:" + std::to_string(port_); }
  int port() const { return port_; }
  void kill9() { process_.reset(); }  // ChildProcess sends SIGKILL when it is still running
  std::string log() const { return slurp(dir_ + "/api.log"); }
  const std::string& token() const { return token_; }

 private:
  std::string dir_, port_file_, token_;
  int port_ = 0;
  std::unique_ptr<ChildProcess> process_;
};

struct CliRun {
  int code;
  std::string out, err;
};

// `env`: more "NAME=value " assignments for the command's environment.
CliRun cli(const std::string& api, const std::string& args, const std::string& env = "") {
  static int n = 0;
  const std::string err =
      testing::TempDir() + "/cli_e2e_err_" + std::to_string(getpid()) + "_" + std::to_string(n++);
  const std::string cmd =
      env + "ACTIVESENSE_API=" + api + " " ACTIVESENSE_CLI " " + args + " 2>'" + err + "'";
  FILE* p = popen(cmd.c_str(), "r");
  std::string out;
  std::array<char, 4096> buf{};
  while (std::size_t k = fread(buf.data(), 1, buf.size(), p)) out.append(buf.data(), k);
  const int status = pclose(p);
  CliRun r{WEXITSTATUS(status), out, slurp(err)};
  fs::remove(err);
  return r;
}

std::string fresh_dir(const std::string& name) {
  const std::string dir = testing::TempDir() + "/cli_e2e_" + name + "_" + std::to_string(getpid());
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

std::string write_config(const std::string& dir, const std::string& name, const std::string& text) {
  const std::string path = dir + "/" + name;
  std::ofstream(path) << text;
  return path;
}

constexpr const char* kConfig =
    R"({"name": "e2e", "training": {"episodes_per_batch": 2, "max_batches": 2}})";

// The token from --token, --token-file and the environment; none, a wrong one, a read one for a
// write, a hostile file: each refused with what to do, the API's 401/403 exit 1, bad input 2.
TEST(CliAgainstApi, TokensFromFlagFileAndEnvironmentAndTheirRefusals) {
  const std::string dir = fresh_dir("tokens");
  Api api(dir, 189);
  const std::string read = activesense::testing_support::make_api_token(
      ACTIVESENSE_API_BINARY, dir + "/results.sqlite", "read");
  ASSERT_FALSE(read.empty());
  const std::string config = write_config(dir, "c.json", kConfig);
  // No token at all (the default file is relative to the working directory: none here).
  const CliRun none = cli(api.url(), "list", "ACTIVESENSE_TOKEN= ");
  EXPECT_EQ(none.code, 1);
  EXPECT_EQ(none.err.rfind("activesense: UNAUTHENTICATED: ", 0), 0u) << none.err;
  EXPECT_NE(none.err.find("no token was sent"), std::string::npos) << none.err;
  const std::string wrong = "as_000000000000_" + std::string(64, 'a');
  const CliRun bad = cli(api.url(), "list --token " + wrong);
  EXPECT_EQ(bad.code, 1);
  EXPECT_NE(bad.err.find("the token sent was refused"), std::string::npos) << bad.err;
  // A read token lists and is refused a submission; the write token (environment) submits.
  const CliRun listed = cli(api.url(), "list --token " + read);
  EXPECT_EQ(listed.code, 0) << listed.err;
  const CliRun refused = cli(api.url(), "submit " + config + " --token " + read);
  EXPECT_EQ(refused.code, 1);
  EXPECT_EQ(refused.err.rfind("activesense: FORBIDDEN: ", 0), 0u) << refused.err;
  // From a file (a trailing newline is fine), and through ACTIVESENSE_TOKEN_FILE.
  std::ofstream(dir + "/read.token") << read << "\n";
  EXPECT_EQ(cli(api.url(), "list --token-file " + dir + "/read.token").code, 0);
  EXPECT_EQ(
      cli(api.url(), "list", "ACTIVESENSE_TOKEN= ACTIVESENSE_TOKEN_FILE=" + dir + "/read.token ")
          .code,
      0);
  const CliRun read_env_submit =
      cli(api.url(), "submit " + config, "ACTIVESENSE_TOKEN=" + read + " ");
  EXPECT_EQ(read_env_submit.code, 1) << read_env_submit.err;
  // Hostile files: a space or control character inside (it would go into a header), too long,
  // missing: usage errors before any request.
  std::ofstream(dir + "/space.token") << "as_1 2";
  std::ofstream(dir + "/crlf.token") << "as_1\r\nX-Injected: 1";
  std::ofstream(dir + "/huge.token") << std::string(5000, 'a');
  for (const std::string f : {"space.token", "crlf.token", "huge.token", "missing.token"}) {
    const CliRun r = cli(api.url(), "list --token-file " + dir + "/" + f);
    EXPECT_EQ(r.code, 2) << f << ": " << r.err;
    EXPECT_NE(r.err.find("--token-file"), std::string::npos) << f << ": " << r.err;
  }
  // policy pull (what robots run) takes the token the same way: none is a 401.
  const CliRun pull =
      cli(api.url(), "policy pull --experiment exp-000000000000 -o " + dir + "/p.json",
          "ACTIVESENSE_TOKEN= ");
  EXPECT_NE(pull.code, 0);
  EXPECT_NE(pull.err.find("UNAUTHENTICATED"), std::string::npos) << pull.err;
  const CliRun pulled = cli(
      api.url(), "policy pull --experiment exp-000000000000 -o " + dir + "/p.json --token " + read);
  EXPECT_EQ(pulled.err.find("UNAUTHENTICATED"), std::string::npos) << pulled.err;
}

TEST(CliAgainstApi, LifecycleWithoutALearner) {
  const std::string dir = fresh_dir("lifecycle");
  Api api(dir, 185);
  const std::string config = write_config(dir, "c.json", kConfig);
  const CliRun a = cli(api.url(), "submit " + config + " --submission-id sub-e2e");
  ASSERT_EQ(a.code, 0) << a.err << api.log();
  const std::string id = a.out.substr(0, a.out.find('\n'));
  EXPECT_EQ(id.rfind("exp-", 0), 0u) << a.out;
  EXPECT_NE(a.err.find("(PENDING)"), std::string::npos) << a.err;
  // The same submission id and body: the same experiment; another body: a conflict.
  const CliRun b = cli(api.url(), "submit " + config + " --submission-id sub-e2e");
  EXPECT_EQ(b.code, 0) << b.err;
  EXPECT_EQ(b.out, a.out);
  const std::string other =
      write_config(dir, "o.json", R"({"name": "other", "training": {"max_batches": 1}})");
  const CliRun c = cli(api.url(), "submit " + other + " --submission-id sub-e2e");
  EXPECT_EQ(c.code, 1);
  EXPECT_EQ(c.err.rfind("activesense: RESOURCE_CONFLICT: ", 0), 0u) << c.err;

  const CliRun s = cli(api.url(), "status " + id + " --json");
  ASSERT_EQ(s.code, 0) << s.err;
  const json e = json::parse(s.out);
  EXPECT_EQ(e["state"], "PENDING");  // no learner: not an error, it waits
  EXPECT_EQ(e["progress"]["batches_total"], 2);
  EXPECT_EQ(e["submission_id"], "sub-e2e");
  const CliRun r = cli(api.url(), "results " + id);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("PENDING"), std::string::npos) << r.out;

  const CliRun d = cli(api.url(), "delete " + id);
  EXPECT_EQ(d.code, 1);
  EXPECT_EQ(d.err.rfind("activesense: INVALID_STATE: ", 0), 0u) << d.err;
  const CliRun stop = cli(api.url(), "stop " + id);
  EXPECT_EQ(stop.code, 0) << stop.err;
  EXPECT_EQ(stop.out, "experiment " + id + ": STOPPED\n");
  const CliRun again = cli(api.url(), "stop " + id);
  EXPECT_EQ(again.code, 1);
  EXPECT_EQ(again.err.rfind("activesense: INVALID_STATE: ", 0), 0u) << again.err;
  EXPECT_EQ(cli(api.url(), "delete " + id).code, 0);
  const CliRun gone = cli(api.url(), "status " + id);
  EXPECT_EQ(gone.code, 1);
  EXPECT_EQ(gone.err.rfind("activesense: RESOURCE_DOES_NOT_EXIST: ", 0), 0u) << gone.err;
  const CliRun policy = cli(api.url(), "policy " + id + " -o " + dir + "/p.json");
  EXPECT_EQ(policy.code, 1);
  EXPECT_FALSE(fs::exists(dir + "/p.json"));
  // A hostile id is refused by the CLI, before any request.
  EXPECT_EQ(cli(api.url(), "status ../../etc/passwd").code, 2);
}

TEST(CliAgainstApi, ListFollowsTheApisPageTokens) {
  const std::string dir = fresh_dir("list");
  Api api(dir, 186);
  const std::string config = write_config(dir, "c.json", kConfig);
  std::vector<std::string> ids;
  for (int i = 0; i < 5; ++i) {
    const CliRun r = cli(api.url(), "submit " + config);
    ASSERT_EQ(r.code, 0) << r.err;
    ids.push_back(r.out.substr(0, r.out.find('\n')));
  }
  ASSERT_EQ(cli(api.url(), "stop " + ids[1]).code, 0);
  const CliRun all = cli(api.url(), "list --json --page-size 2");
  ASSERT_EQ(all.code, 0) << all.err;
  const json listed = json::parse(all.out);
  ASSERT_EQ(listed.size(), ids.size());
  for (std::size_t i = 0; i < ids.size(); ++i) EXPECT_EQ(listed[i]["id"], ids[i]);
  const CliRun pending = cli(api.url(), "list --json --page-size 1 --state PENDING");
  ASSERT_EQ(pending.code, 0) << pending.err;
  const json p = json::parse(pending.out);
  EXPECT_EQ(p.size(), 4u);
  for (const auto& e : p) EXPECT_NE(e["id"], ids[1]);
  const CliRun three = cli(api.url(), "list --max-results 3 --page-size 2");
  ASSERT_EQ(three.code, 0);
  EXPECT_NE(three.out.find(ids[2]), std::string::npos) << three.out;
  EXPECT_EQ(three.out.find(ids[3]), std::string::npos) << three.out;
}

TEST(CliAgainstApi, WaitOutlivesAnApiRestartAndEndsOnStop) {
  const std::string dir = fresh_dir("restart");
  auto api = std::make_unique<Api>(dir, 187);
  const int port = api->port();
  const std::string url = api->url();
  const std::string config = write_config(dir, "c.json", kConfig);
  const CliRun s = cli(url, "submit " + config + " --submission-id waited");
  ASSERT_EQ(s.code, 0) << s.err;
  const std::string id = s.out.substr(0, s.out.find('\n'));
  // The same submission again, idempotent, is how a second terminal follows an experiment.
  ChildProcess waiter(ACTIVESENSE_CLI,
                      {"submit", config, "--submission-id", "waited", "--wait", "--poll-s", "0.05",
                       "--unreachable-s", "60", "--api", url},
                      dir + "/waiter.log");
  for (int i = 0; i < 1000 && waiter.log().find("already submitted") == std::string::npos; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  ASSERT_NE(waiter.log().find("already submitted"), std::string::npos) << waiter.log();
  // Take the API away without warning; bring it back on the same port and database.
  api->kill9();
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_TRUE(waiter.running()) << waiter.log();
  api = std::make_unique<Api>(dir, 187, port);
  const CliRun stop = cli(url, "stop " + id);
  EXPECT_EQ(stop.code, 0) << stop.err << api->log();
  EXPECT_EQ(waiter.wait(30), 1) << waiter.log();  // STOPPED is not SUCCEEDED
  EXPECT_NE(waiter.log().find("experiment " + id + " STOPPED"), std::string::npos) << waiter.log();
}

// The whole experiment on a real cluster: API, one learner, two workers; `submit --wait` follows it
// to SUCCEEDED and prints the tables (tuning, Table 1, paired differences); the stored results and
// the policy agree.
constexpr const char* kClusterConfig =
    R"({"name": "cluster", "training": {"episodes_per_batch": 2, "max_batches": 2},
        "evaluation": {"tuning_episodes": 2, "evaluation_episodes": 3, "baselines": ["pointing"],
                       "also": [], "tuning_values": [0.5, 1.0]}})";

TEST(CliAgainstApi, SubmitWaitRunsTheWholeExperimentOnTheCluster) {
  const std::string dir = fresh_dir("cluster");
  Api api(dir, 188);
  ChildProcess learner(ACTIVESENSE_LEARNER,
                       {"--domain", "188", "--id", "learner0", "--state-dir", dir + "/learner"},
                       dir + "/learner.log");
  ChildProcess worker0(ACTIVESENSE_WORKER, {"--domain", "188", "--id", "w0"}, dir + "/w0.log");
  ChildProcess worker1(ACTIVESENSE_WORKER, {"--domain", "188", "--id", "w1"}, dir + "/w1.log");
  const std::string config = write_config(dir, "c.json", kClusterConfig);
  ChildProcess waiter(ACTIVESENSE_CLI,
                      {"submit", config, "--wait", "--poll-s", "0.1", "--api", api.url()},
                      dir + "/waiter.log");
  ASSERT_EQ(waiter.wait(300), 0) << waiter.log() << "\n--- api\n"
                                 << api.log() << "\n--- learner\n"
                                 << learner.log();
  const std::string out = waiter.log();
  const std::string id = out.substr(0, out.find('\n'));
  EXPECT_NE(out.find("experiment " + id + " SUCCEEDED"), std::string::npos) << out;
  EXPECT_NE(out.find("learning curve"), std::string::npos) << out;
  const CliRun r = cli(api.url(), "results " + id + " --json");
  ASSERT_EQ(r.code, 0) << r.err;
  const json j = json::parse(r.out);
  EXPECT_EQ(j["experiment"]["state"], "SUCCEEDED");
  ASSERT_EQ(j["batches"].size(), 2u);
  EXPECT_EQ(j["batches"][1]["report"]["policy_version"], 2);
  const CliRun p = cli(api.url(), "policy " + id + " -o " + dir + "/policy.json");
  ASSERT_EQ(p.code, 0) << p.err;
  EXPECT_NE(p.err.find("policy version 2"), std::string::npos) << p.err;
  // Written with its signature, which verifies with the API's public key.
  auto key = activesense::PolicyPublicKey::read_pem_file(dir + "/policy-signing.pub");
  ASSERT_TRUE(key) << key.error();
  auto signed_policy = activesense::read_signed_policy_file(dir + "/policy.json", key.value());
  ASSERT_TRUE(signed_policy) << signed_policy.error();
  EXPECT_EQ(signed_policy->experiment, id);
  // (Which phases the progress bar showed depends on timing; the fake API's test checks each.)
  for (const char* part : {"tuning of the baselines", "Table 1", "paired differences"})
    EXPECT_NE(out.find(part), std::string::npos) << part << "\n" << out;
  ASSERT_EQ(j["evaluations"].size(), 1u) << r.out;
  const json& results = j["evaluations"][0];
  ASSERT_EQ(results["evaluation"].size(), 2u) << results.dump();  // learned, pointing
  EXPECT_EQ(results["evaluation"][0]["policy"], "learned");
  EXPECT_EQ(results["evaluation"][0]["summary"]["episodes"], 3);
  EXPECT_EQ(results["tuning"][0]["points"].size(), 2u);
  EXPECT_EQ(results["paired"].size(), 1u);
}

}  // namespace
