// The harness of the service tests: the learner, the worker and the CLI as child processes on
// loopback DDS (each test its own domain), their logs, status files and the learner's SQLite
// store read back, and a participant of the test's own to submit experiments and watch statuses
// on DDS as a submitter would. Test-only, header-only.
#pragma once

#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sqlite3.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "dds/dds.hpp"
#include "episode/episode_wire.hpp"
#include "support/eventually.hpp"
#include "wire/topics.hpp"

extern char** environ;

namespace activesense::service_test {

using Clock = std::chrono::steady_clock;
namespace fs = std::filesystem;

// A child process, killed (SIGKILL) if still running when dropped.
class Process {
 public:
  Process(const std::string& binary, const std::vector<std::string>& args, const std::string& log) {
    std::ostringstream cmd;  // (a stream: GCC 12 warns falsely on chained string +)
    cmd << "exec '" << binary << "'";
    for (const auto& a : args) cmd << " '" << a << "'";
    cmd << " >>'" << log << "' 2>&1";
    std::vector<std::string> all = {"/bin/sh", "-c", cmd.str()};
    std::vector<char*> argv;
    for (auto& a : all) argv.push_back(a.data());
    argv.push_back(nullptr);
    if (posix_spawn(&pid_, "/bin/sh", nullptr, nullptr, argv.data(), environ) != 0) pid_ = -1;
  }
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;
  ~Process() {
    if (pid_ > 0 && !exited_) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
  }
  void kill9() {
    kill(pid_, SIGKILL);
    waitpid(pid_, nullptr, 0);
    exited_ = true;
  }
  void terminate() { kill(pid_, SIGTERM); }
  // Waits for the exit; returns the exit code, or -1 on timeout.
  int wait(double seconds) {
    const auto end = Clock::now() + std::chrono::duration<double>(seconds);
    while (Clock::now() < end) {
      int status = 0;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        exited_ = true;
        return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return -1;
  }

 private:
  pid_t pid_ = -1;
  bool exited_ = false;
};

struct Fixture {
  fs::path dir;
  std::string domain;
  explicit Fixture(const std::string& name, int domain_id)
      : dir(fs::path(testing::TempDir()) / ("dist-" + name + "-" + std::to_string(getpid()))),
        domain(std::to_string(domain_id)) {
    fs::remove_all(dir);
    fs::create_directories(dir);
  }
  ~Fixture() { fs::remove_all(dir); }
  std::string path(const std::string& f) const { return (dir / f).string(); }
  std::string write(const std::string& name, const std::string& text) const {
    std::ofstream(path(name)) << text;
    return path(name);
  }
  std::unique_ptr<Process> learner(const std::string& config, const std::string& state,
                                   std::vector<std::string> extra = {}) const {
    std::vector<std::string> args = {
        "--domain",           domain, "--state-dir", path(state), "--exit-when-done",
        "--worker-timeout-s", "1.5"};
    if (!config.empty()) args.insert(args.end(), {"--experiment", config});
    args.insert(args.end(), extra.begin(), extra.end());
    return std::make_unique<Process>(ACTIVESENSE_LEARNER, args, path("learner.log"));
  }
  std::unique_ptr<Process> worker(const std::string& id) const {
    return std::make_unique<Process>(ACTIVESENSE_WORKER,
                                     std::vector<std::string>{"--domain", domain, "--id", id},
                                     path("worker-" + id + ".log"));
  }
  std::string log(const std::string& name) const {
    std::ifstream in(path(name));
    return std::string((std::istreambuf_iterator<char>(in)), {});
  }
};

inline nlohmann::json read_json(const std::string& p) {
  std::ifstream in(p);
  if (!in) return nullptr;
  return nlohmann::json::parse(in, nullptr, false);
}

inline std::vector<double> weights_of(const std::string& policy_path) {
  const auto j = read_json(policy_path);
  if (!j.is_object() || !j.contains("weights")) return {};
  return j["weights"].get<std::vector<double>>();
}

// The weights `activesense train` gets for this configuration.
inline std::vector<double> train_weights(const Fixture& f, const std::string& config) {
  Process train(ACTIVESENSE_CLI,
                {"train", "--out", f.path("train"), "--overwrite", "--config", config},
                f.path("train.log"));
  EXPECT_EQ(train.wait(120), 0) << f.log("train.log");
  return weights_of(f.path("train/policy.json"));
}

inline nlohmann::json status_of(const Fixture& f, const std::string& state, const std::string& id) {
  return read_json(f.path(state + "/experiments/" + id + "/status.json"));
}

// Waits until pred(status) holds; false on timeout.
template <class P>
bool wait_status(const Fixture& f, const std::string& state, const std::string& id, P pred,
                 double seconds = 60) {
  return testing_support::poll_until(
      [&] {
        const auto s = status_of(f, state, id);
        return s.is_object() && pred(s);
      },
      seconds, std::chrono::milliseconds(20));
}

// (episode index, worker) of every stored episode, straight from the learner's SQLite file.
inline std::vector<std::pair<long, std::string>> stored_episodes(const std::string& db_path,
                                                                 const std::string& id) {
  std::vector<std::pair<long, std::string>> out;
  sqlite3* db = nullptr;
  if (sqlite3_open_v2(db_path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) return out;
  sqlite3_stmt* s = nullptr;
  sqlite3_prepare_v2(db,
                     "SELECT episode_index, worker_id FROM episodes WHERE experiment_id = ? "
                     "ORDER BY episode_index;",
                     -1, &s, nullptr);
  sqlite3_bind_text(s, 1, id.c_str(), -1, SQLITE_TRANSIENT);
  while (sqlite3_step(s) == SQLITE_ROW)
    out.emplace_back(sqlite3_column_int64(s, 0),
                     reinterpret_cast<const char*>(sqlite3_column_text(s, 1)));
  sqlite3_finalize(s);
  sqlite3_close(db);
  return out;
}

inline void expect_every_index_once(const std::vector<std::pair<long, std::string>>& rows,
                                    long total) {
  ASSERT_EQ(static_cast<long>(rows.size()), total);
  for (long i = 0; i < total; ++i) EXPECT_EQ(rows[i].first, i);
}

inline std::string numbered(const char* prefix, int i) {
  std::ostringstream s;
  s << prefix << i;
  return s.str();
}

// The test's own DDS participant: submits experiments as submit-dds does, and keeps the last
// status of every experiment id it saw (the status topic as a submitter sees it).
class Submitter {
 public:
  explicit Submitter(int domain_id) {
    dds::DomainOptions o;
    o.domain_id = static_cast<std::uint32_t>(domain_id);
    auto p = dds::Participant::create(o);
    EXPECT_TRUE(p) << p.error();
    participant_ = std::move(p.value());
    auto w = dds::open_writer<activesense_msg_Experiment>(*participant_);
    auto r = dds::open_reader<activesense_msg_ExperimentStatus>(*participant_);
    EXPECT_TRUE(w && r);
    writer_ = std::move(w.value());
    reader_ = std::move(r.value());
  }
  // Waits for the learner's reader, writes, and waits for the acknowledgement. The claim's
  // defaults are submit-dds's direct mode (any learner, attempt 1, RUNNING).
  bool submit(const std::string& id, const std::string& config_json,
              const std::string& warm_start_json = "", const std::string& learner_id = "*",
              int attempt = 1, const std::string& state = "RUNNING") {
    const auto end = Clock::now() + std::chrono::seconds(20);
    while (writer_.matched_readers() == 0 && Clock::now() < end)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    activesense_msg_Experiment m{};
    m.experiment_id = dds::borrow_string(id);
    m.config_json = dds::borrow_string(config_json);
    m.warm_start_json = dds::borrow_string(warm_start_json);
    m.learner_id = dds::borrow_string(learner_id);
    m.attempt = attempt;
    m.state = dds::borrow_string(state);
    return writer_.matched_readers() > 0 && writer_.write(m) && writer_.wait_for_acks(10.0);
  }
  struct Seen {
    std::string state, error, learner_id, phase;
    int attempt = 0;
  };
  // Waits until the status of `id` satisfies pred; false on timeout.
  template <class P>
  bool wait_status(const std::string& id, P pred, double seconds = 30) {
    const auto end = Clock::now() + std::chrono::duration<double>(seconds);
    if (const auto seen = last_.find(id); seen != last_.end() && pred(seen->second)) return true;
    while (Clock::now() < end) {
      bool hit = false;
      reader_.take([&](const activesense_msg_ExperimentStatus& s) {
        Seen seen{s.state ? s.state : "", s.error ? s.error : "", s.learner_id ? s.learner_id : "",
                  s.phase ? s.phase : "", s.attempt};
        const std::string key = s.experiment_id ? s.experiment_id : "";
        if (key == id && pred(seen)) hit = true;
        last_[key] = seen;
        history_.emplace_back(key, seen);
      });
      if (hit) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return false;
  }
  const std::map<std::string, Seen>& last() const { return last_; }
  // Every status seen by wait_status, in arrival order: (experiment id, status).
  const std::vector<std::pair<std::string, Seen>>& history() const { return history_; }

 private:
  std::unique_ptr<dds::Participant> participant_;
  dds::Writer<activesense_msg_Experiment> writer_;
  dds::Reader<activesense_msg_ExperimentStatus> reader_;
  std::map<std::string, Seen> last_;
  std::vector<std::pair<std::string, Seen>> history_;
};

}  // namespace activesense::service_test
