// The command line through a real process: --help, exit code 2 with a message on bad input, and a
// JSON summary whose counts add up.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>

namespace {

struct Output {
  int code;
  std::string out;
};

Output run(const std::string& args) {
  const std::string cmd = std::string(ACTIVESENSE_CLI) + " " + args + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  std::string out;
  std::array<char, 4096> buf{};
  while (std::size_t n = fread(buf.data(), 1, buf.size(), p)) out.append(buf.data(), n);
  const int status = pclose(p);
  return {WEXITSTATUS(status), out};
}

TEST(Cli, HelpExplainsEveryCommand) {
  const Output o = run("--help");
  EXPECT_EQ(o.code, 0);
  EXPECT_NE(o.out.find("simulate"), std::string::npos);
  const Output s = run("simulate --help");
  EXPECT_EQ(s.code, 0);
  for (const char* flag :
       {"--policy", "--episodes", "--seed", "--opponent", "--threads", "--json", "--trace"})
    EXPECT_NE(s.out.find(flag), std::string::npos) << flag;
}

TEST(Cli, BadInputExitsWithCode2AndAMessage) {
  for (const char* args : {"simulate --bogus", "simulate --episodes zero", "simulate --episodes 0",
                           "simulate --policy nonsense", "simulate --config /nonexistent.json",
                           "frobnicate", "simulate --policy /nonexistent.json"}) {
    const Output o = run(args);
    EXPECT_EQ(o.code, 2) << args << ": " << o.out;
    EXPECT_FALSE(o.out.empty()) << args;
  }
}

TEST(Cli, SimulatePrintsAConsistentJsonSummary) {
  const Output o = run("simulate --policy pointing --episodes 6 --seed 3 --threads 2 --json");
  ASSERT_EQ(o.code, 0) << o.out;
  const auto j = nlohmann::json::parse(o.out.substr(o.out.find('{')));
  EXPECT_EQ(j["episodes"], 6);
  EXPECT_EQ(j["goals"].get<int>() + j["misses"].get<int>() + j["kick_failures"].get<int>() +
                j["lost_balls"].get<int>() + j["time_limits"].get<int>(),
            6);
}

TEST(Cli, TraceWritesOneEpisodeFrameByFrame) {
  const std::string path = testing::TempDir() + "/trace.jsonl";
  const Output o = run("simulate --policy ball --episodes 1 --trace " + path);
  ASSERT_EQ(o.code, 0) << o.out;
  FILE* f = fopen(path.c_str(), "r");
  ASSERT_NE(f, nullptr);
  char line[8192];
  int frames = 0, decisions = 0;
  while (fgets(line, sizeof line, f)) {
    const auto j = nlohmann::json::parse(line);
    frames += j.contains("frame");
    decisions += j.contains("decision");
    if (j.contains("frame")) {
      EXPECT_TRUE(j.contains("true_pose") && j.contains("est_pose") && j.contains("detections"));
    }
  }
  fclose(f);
  EXPECT_GT(frames, 15);
  EXPECT_GT(decisions, 1);
}

}  // namespace
