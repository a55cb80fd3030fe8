// Hostile DDS messages against a real activesense-learner process on loopback (DDS domain 142,
// used by no other test): Experiments whose ids are paths, empty or too long, or whose
// configuration is missing, are refused by the wire's decode with the field named in the learner's
// log; nothing is written outside its state directory, nothing is stored, and a good experiment
// submitted next is accepted as usual.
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

#include "support/eventually.hpp"
#include "wire/messages.hpp"
#include "wire/topics.hpp"

extern char** environ;

namespace activesense {
namespace {

using Clock = std::chrono::steady_clock;
namespace fs = std::filesystem;
constexpr std::uint32_t kDomain = 142;

constexpr testing_support::Eventually eventually{30, std::chrono::milliseconds(10)};

std::string read(const fs::path& p) {
  std::ifstream in(p);
  return std::string((std::istreambuf_iterator<char>(in)), {});
}

TEST(HostileMessages, ExperimentsWithBadIdsAreRefusedAndWriteNothingOutsideTheStateDirectory) {
  // root/a/b/state: "../../x" from the state directory would land in root/a/x... or root/x.
  const fs::path root = fs::path(testing::TempDir()) / ("hostile-" + std::to_string(getpid()));
  fs::remove_all(root);
  const fs::path state = root / "a" / "b" / "state";
  fs::create_directories(state);
  const fs::path log = root / "learner.log";
  std::ostringstream cmd;
  cmd << "exec '" << ACTIVESENSE_LEARNER << "' --domain " << kDomain << " --state-dir '"
      << state.string() << "' >'" << log.string() << "' 2>&1";
  std::string sh = "/bin/sh", c = "-c", line = cmd.str();
  char* argv[] = {sh.data(), c.data(), line.data(), nullptr};
  pid_t pid = -1;
  ASSERT_EQ(posix_spawn(&pid, "/bin/sh", nullptr, nullptr, argv, environ), 0);

  dds::DomainOptions o;
  o.domain_id = kDomain;
  auto p = dds::Participant::create(o);
  ASSERT_TRUE(p) << p.error();
  auto w = dds::open_writer<activesense_msg_Experiment>(*p.value());
  ASSERT_TRUE(w) << w.error();
  ASSERT_TRUE(eventually([&] { return w->matched_readers() > 0; })) << read(log);

  const std::string config = R"({"name": "x", "training": {"max_batches": 1}})", none;
  const std::string absolute = (root / "abs").string(), long_id(65, 'a');
  const std::vector<std::pair<std::string, std::string>> hostile = {
      {"../../x", "experiment_id must start with"},
      {"../../../escape", "experiment_id must start with"},
      {absolute, "experiment_id must start with"},
      {"", "experiment_id must not be empty"},
      {"a/../../b", "experiment_id may hold only"},
      {long_id, "experiment_id is longer than 64"}};
  for (const auto& [id, named] : hostile) {
    activesense_msg_Experiment m{};
    m.experiment_id = dds::borrow_string(id);
    m.config_json = dds::borrow_string(config);
    m.warm_start_json = dds::borrow_string(none);
    ASSERT_TRUE(w->write(m));
  }
  activesense_msg_Experiment missing{};
  const std::string ok_id = "fine";
  missing.experiment_id = dds::borrow_string(ok_id);
  missing.warm_start_json = dds::borrow_string(none);  // config_json null: travels as ""
  ASSERT_TRUE(w->write(missing));
  ASSERT_TRUE(w->wait_for_acks(10.0));
  ASSERT_TRUE(eventually([&] {
    const std::string text = read(log);
    std::size_t n = 0;
    for (std::size_t at = text.find("refused a submission"); at != std::string::npos;
         at = text.find("refused a submission", at + 1))
      ++n;
    return n >= hostile.size() + 1;
  })) << read(log);
  const std::string text = read(log);
  for (const auto& [id, named] : hostile)
    EXPECT_NE(text.find("refused a submission: Experiment: " + named), std::string::npos)
        << named << "\n"
        << text;
  EXPECT_NE(text.find("refused a submission: Experiment: config_json is empty"), std::string::npos)
      << text;
  // Nothing landed beside or above the state directory.
  for (const fs::path& outside : {root / "x", root / "a" / "x", root / "escape", root / "abs",
                                  root / "b", root / "a" / "b" / "x"})
    EXPECT_FALSE(fs::exists(outside)) << outside;
  EXPECT_FALSE(fs::exists(state / "experiments" / "fine"));

  // The learner is alive and takes a good experiment.
  const wire::Experiment good{wire::ExperimentId::parse("good-1").value(), config, ""};
  ASSERT_TRUE(w->write(wire::to_message(good)));
  EXPECT_TRUE(eventually([&] { return fs::exists(state / "experiments" / "good-1"); }))
      << read(log);
  EXPECT_EQ(waitpid(pid, nullptr, WNOHANG), 0) << read(log);
  kill(pid, SIGTERM);
  int status = 0;
  waitpid(pid, &status, 0);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << read(log);
  fs::remove_all(root);
}

}  // namespace
}  // namespace activesense
