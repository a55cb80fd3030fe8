// What the robot-side tests share: a cluster on loopback DDS (activesense-api, a learner,
// workers) that runs a small experiment, shell commands with their output in files, and reading
// a policy file without ever throwing.
#pragma once

#include <sys/wait.h>

#include <cstdlib>
#include <functional>
#include <map>

#include "api/api_harness.hpp"
#include "policy/policy_signature.hpp"
#include "support/eventually.hpp"

namespace activesense::robot_test {

using namespace activesense::api_test;

inline constexpr testing_support::Eventually eventually{120, std::chrono::milliseconds(50)};

inline std::string read_text(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), {});
}

inline std::string quoted(const std::string& s) { return "'" + s + "'"; }

// `command` through /bin/sh; its exit code (-1 when it did not exit normally).
inline int shell(const std::string& command) {
  const int status = std::system(command.c_str());
  return status != -1 && WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

inline std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) out.push_back(line);
  return out;
}

// The API, one learner and the named workers on a DDS domain of the test's own (190-199).
struct Cluster {
  fs::path dir;
  std::string domain;
  std::unique_ptr<ApiProcess> api;
  std::string read_token;
  std::string public_key_path;
  std::map<std::string, std::unique_ptr<ChildProcess>> processes;

  Cluster(const std::string& name, int domain_id)
      : dir(fresh_dir(name)), domain(std::to_string(domain_id)) {
    api = std::make_unique<ApiProcess>(dir, std::vector<std::string>{"--domain", domain});
    // A robot needs only a read token: `policy pull` runs (popen and ChildProcess inherit the
    // environment) carry one.
    read_token = make_token(api->db_path(), "read");
    ::setenv("ACTIVESENSE_TOKEN", read_token.c_str(), 1);
    // ... and the API's public key, which `policy`, `policy pull` and `policy act` verify with.
    public_key_path = (dir / "policy-signing.pub").string();
    shell("'" ACTIVESENSE_API "' signing-key show-public --db '" + api->db_path() + "' > '" +
          public_key_path + "' 2>/dev/null");
    ::setenv("ACTIVESENSE_PUBLIC_KEY", public_key_path.c_str(), 1);
    processes["learner"] = std::make_unique<ChildProcess>(
        ACTIVESENSE_LEARNER,
        std::vector<std::string>{"--domain", domain, "--id", "learner", "--state-dir",
                                 (dir / "state-learner").string(), "--worker-timeout-s", "1.5",
                                 "--solver-threads", "1"},
        (dir / "learner.log").string());
  }
  void worker(const std::string& id) {
    processes[id] = std::make_unique<ChildProcess>(
        ACTIVESENSE_WORKER, std::vector<std::string>{"--domain", domain, "--id", id},
        (dir / (id + ".log")).string());
  }
  void kill(const std::string& id) { processes.erase(id); }  // SIGKILL
  std::string url() const { return "http://127.0.0.1:" + std::to_string(api->port()); }
  PolicyPublicKey public_key() const { return PolicyPublicKey::read_pem_file(public_key_path).value(); }
  Json get(const std::string& path) const { return body_of(api->client()->Get(path.c_str())); }
  std::string logs() const {
    std::string out;
    for (const auto& [id, p] : processes) out += "--- " + id + "\n" + p->log();
    return out;
  }
};

// Training only, no evaluation: `batches` batches of 4 episodes.
inline Json run_config(int batches) {
  return Json{{"training", {{"max_batches", batches}, {"episodes_per_batch", 4}}},
              {"evaluation", {{"enabled", false}}}};
}

}  // namespace activesense::robot_test
