// `activesense submit-dds` as a real process against a fake learner on loopback (DDS domains 141
// and 144, used by no other test): ids go through ExperimentId (exit 2 naming --id),
// --status-timeout is validated, --wait gives up with exit 1 when no status arrives, ignores
// statuses it cannot decode, and ends on the final state with the state's name and the matching
// exit code.
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "support/child_process.hpp"
#include "wire/messages.hpp"
#include "wire/topics.hpp"

extern char** environ;

namespace activesense {
namespace {

using Clock = std::chrono::steady_clock;
namespace fs = std::filesystem;
// A domain per test that publishes: ctest runs them side by side.
constexpr std::uint32_t kDomain = 141, kFinalDomain = 144;

// Runs `activesense submit-dds ARGS` in the background; its output goes to a log file.
class Submit : public testing_support::ChildProcess {
 public:
  Submit(std::vector<std::string> args, const std::string& log)
      : ChildProcess(ACTIVESENSE_CLI, with_command(std::move(args)), log) {}

 private:
  static std::vector<std::string> with_command(std::vector<std::string> args) {
    args.insert(args.begin(), "submit-dds");
    return args;
  }
};

struct Files {
  fs::path dir = fs::path(testing::TempDir()) / ("submit-" + std::to_string(getpid()));
  Files() { fs::create_directories(dir); }
  ~Files() { fs::remove_all(dir); }
  std::string write(const std::string& name, const std::string& text) const {
    std::ofstream(dir / name) << text;
    return (dir / name).string();
  }
  std::string log(const std::string& name) const { return (dir / name).string(); }
};

constexpr const char* kConfig = R"({"evaluation": {"enabled": false},
        "name": "sub", "training": {"max_batches": 2}})";

TEST(SubmitDds, HostileIdsAndBadTimeoutsExitTwoNamingTheFlag) {
  Files f;
  const std::string config = f.write("c.json", kConfig);
  const std::string dotted = f.write("dotted.json", R"({"name": "../../escape"})");
  struct Case {
    std::vector<std::string> args;
    const char* named;
  };
  const std::vector<Case> cases = {
      {{config, "--id", ""}, "--id must not be empty"},
      {{config, "--id", "../../x"}, "--id must start with a letter or a digit"},
      {{config, "--id", "/tmp/abs"}, "--id must start with a letter or a digit"},
      {{config, "--id", "a/b"}, "--id may hold only"},
      {{config, "--id", std::string(65, 'a')}, "--id must be at most 64"},
      {{dotted}, "the configuration's name (or --id) must start with"},
      {{config, "--wait", "--status-timeout", "0"},
       "--status-timeout must be a number between 0.1"},
      {{config, "--wait", "--status-timeout", "-5"}, "--status-timeout must be a number between"},
      {{config, "--wait", "--status-timeout", "soon"}, "--status-timeout must be a number"},
      {{config, "--wait", "--status-timeout", "nan"}, "--status-timeout must be a number"},
  };
  for (const auto& c : cases) {
    std::vector<std::string> args = c.args;
    args.insert(args.end(), {"--domain", std::to_string(kDomain), "--timeout", "0.5"});
    Submit s(args, f.log("bad.log"));
    EXPECT_EQ(s.wait(30), 2) << c.named << "\n" << s.log();
    EXPECT_NE(s.log().find(c.named), std::string::npos) << s.log();
    EXPECT_EQ(s.log().find("delivered"), std::string::npos) << s.log();
  }
  EXPECT_FALSE(fs::exists(f.dir / "../../escape"));
}

// What a learner shows submit-dds: an Experiment reader, and a status writer.
struct FakeLearner {
  std::unique_ptr<dds::Participant> p;
  dds::Reader<activesense_msg_Experiment> experiments;
  dds::Writer<activesense_msg_ExperimentStatus> statuses;
  static std::unique_ptr<FakeLearner> create(std::uint32_t domain) {
    dds::DomainOptions o;
    o.domain_id = domain;
    auto p = dds::Participant::create(o);
    if (!p) return nullptr;
    auto e = dds::open_reader<activesense_msg_Experiment>(*p.value());
    auto s = dds::open_writer<activesense_msg_ExperimentStatus>(*p.value());
    if (!e || !s) return nullptr;
    return std::unique_ptr<FakeLearner>(
        new FakeLearner{std::move(p.value()), std::move(e.value()), std::move(s.value())});
  }
  // The id of the first experiment that arrives (empty after 30 s).
  std::string received() {
    std::string id;
    const auto end = Clock::now() + std::chrono::seconds(30);
    while (id.empty() && Clock::now() < end) {
      experiments.take([&](const activesense_msg_Experiment& m) {
        auto e = wire::decode_experiment(m);
        EXPECT_TRUE(e) << e.error();
        if (e) id = e->id.str();
      });
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return id;
  }
};

TEST(SubmitDds, WaitGivesUpWhenNoStatusArrives) {
  Files f;
  auto learner = FakeLearner::create(kDomain);
  ASSERT_TRUE(learner);
  Submit s({f.write("c.json", kConfig), "--domain", std::to_string(kDomain), "--wait",
            "--status-timeout", "1"},
           f.log("silent.log"));
  EXPECT_EQ(learner->received(), "sub");
  // A status it cannot read (a state name of the old protocol) does not count as one.
  const std::string id = "sub", old_state = "running", none;
  activesense_msg_ExperimentStatus m{};
  m.experiment_id = dds::borrow_string(id);
  m.state = dds::borrow_string(old_state);
  m.error = dds::borrow_string(none);
  ASSERT_TRUE(learner->statuses.write(m));
  EXPECT_EQ(s.wait(60), 1) << s.log();
  EXPECT_NE(s.log().find("no status of experiment 'sub' for 1"), std::string::npos) << s.log();
  EXPECT_NE(s.log().find("--status-timeout"), std::string::npos) << s.log();
  EXPECT_NE(s.log().find("ignored a status: ExperimentStatus: state 'running'"), std::string::npos)
      << s.log();
}

TEST(SubmitDds, WaitEndsOnTheFinalStateWithItsName) {
  Files f;
  auto learner = FakeLearner::create(kFinalDomain);
  ASSERT_TRUE(learner);
  const std::string config = f.write("c.json", kConfig);
  for (auto final_state : {wire::ExperimentState::kSucceeded, wire::ExperimentState::kFailed}) {
    // An id per case: statuses are durable, the last one per id reaches a late reader.
    const bool failed = final_state == wire::ExperimentState::kFailed;
    const std::string name = failed ? "run-bad" : "run-ok";
    Submit s({config, "--domain", std::to_string(kFinalDomain), "--id", name, "--wait"},
             f.log("final.log"));
    ASSERT_EQ(learner->received(), name) << s.log();
    const auto id = wire::ExperimentId::parse(name).value();
    const wire::ExperimentStatus running{id, wire::ExperimentState::kRunning, 1, 2, 1, 10, 0, ""};
    ASSERT_TRUE(learner->statuses.write(wire::to_message(running)));
    const wire::ExperimentStatus end{id,
                                     final_state,
                                     failed ? 1 : 2,
                                     2,
                                     2,
                                     20,
                                     0,
                                     failed ? "training.epsilon must be between 0 and 1" : ""};
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    ASSERT_TRUE(learner->statuses.write(wire::to_message(end)));
    EXPECT_EQ(s.wait(60), failed ? 1 : 0) << s.log();
    EXPECT_NE(s.log().find(failed ? "experiment run-bad: FAILED: training.epsilon"
                                  : "experiment run-ok: SUCCEEDED"),
              std::string::npos)
        << s.log();
  }
}

}  // namespace
}  // namespace activesense
