// The command line through a real process: --help, exit code 2 with a message on bad input, and a
// JSON summary whose counts add up.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <utility>
#include <vector>

namespace {

struct Output {
  int code;
  std::string out;
};

// Runs a binary with its standard error folded into the output.
Output run_binary(const std::string& binary, const std::string& args) {
  const std::string cmd = binary + " " + args + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  std::string out;
  std::array<char, 4096> buf{};
  while (std::size_t n = fread(buf.data(), 1, buf.size(), p)) out.append(buf.data(), n);
  const int status = pclose(p);
  return {WEXITSTATUS(status), out};
}

Output run(const std::string& args) { return run_binary(ACTIVESENSE_CLI, args); }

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
                           "frobnicate", "simulate --policy /nonexistent.json",
                           "simulate --policy opponent-near:ball",  // needs --opponent
                           "evaluate --policies ball,opponent-near:../x.json --opponent"}) {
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

nlohmann::json read_json(const std::string& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

std::string write_file(const std::string& name, const std::string& text) {
  const std::string path = testing::TempDir() + "/" + name;
  std::ofstream(path) << text;
  return path;
}

TEST(Cli, EveryCommandHasHelp) {
  for (const char* c : {"train", "lspi", "evaluate", "tune-baseline"}) {
    const Output o = run(std::string(c) + " --help");
    EXPECT_EQ(o.code, 0) << c;
    EXPECT_NE(o.out.find("usage: activesense"), std::string::npos) << c;
  }
}

TEST(Cli, NewCommandsRejectBadInputWithCode2) {
  const std::string bad_config = write_file("bad.json", R"({"training": {"epsilon": 2}})");
  for (const std::string& args : std::vector<std::string>{
           "train", "train --out /tmp/x --batches 0", "train --out /tmp/x --config " + bad_config,
           "train --out /tmp/x --warm-start /nonexistent.json", "lspi --samples /nonexistent",
           "lspi --samples x --out y --format csv", "lspi --samples x --out y --format features",
           "evaluate --policies nonsense", "evaluate --protocol moon", "tune-baseline",
           "tune-baseline --strategy telepathy", "tune-baseline --strategy greedy --values 1"}) {
    const Output o = run(args);
    EXPECT_EQ(o.code, 2) << args << ": " << o.out;
    EXPECT_FALSE(o.out.empty()) << args;
  }
}

// The at-rest mode's rates through `simulate --config`: each bad value named with its range or
// type, exit 2; a stop rate of 0 runs.
TEST(Cli, TheAtRestModesRatesAreCheckedWhereTheConfigIsRead) {
  const std::vector<std::pair<std::string, std::string>> bad = {
      {R"({"filter": {"ball_rest_push_rate_per_s": 0}})",
       "ball_rest_push_rate_per_s must be between 0.05 and 1000, got 0"},
      {R"({"filter": {"ball_rest_push_rate_per_s": 1e9}})", "ball_rest_push_rate_per_s"},
      {R"({"filter": {"ball_rolling_stop_rate_per_s": -1}})",
       "ball_rolling_stop_rate_per_s must be between 0 and 1000, got -1"},
      {R"({"filter": {"ball_rolling_stop_rate_per_s": "fast"}})", "must be a number"},
      {R"({"filter": {"ball_rolling_stop_rate_per_s": {}}})", "must be a number"},
      {R"({"filter": {"ball_rolling_stop_rate_per_s": 1e400}})", "not valid JSON"}};
  int k = 0;
  for (const auto& [text, message] : bad) {
    const std::string config = write_file("rest-rates-" + std::to_string(k++) + ".json", text);
    const Output o = run("simulate --opponent --episodes 1 --config " + config);
    EXPECT_EQ(o.code, 2) << text << ": " << o.out;
    EXPECT_NE(o.out.find(message), std::string::npos) << text << ": " << o.out;
  }
  const std::string zero =
      write_file("rest-rates-zero.json", R"({"filter": {"ball_rolling_stop_rate_per_s": 0}})");
  const Output o = run("simulate --opponent --episodes 1 --threads 1 --config " + zero);
  EXPECT_EQ(o.code, 0) << o.out;
}

TEST(Cli, LspiOnFeaturizedSamplesGivesTheHandCase) {
  // 2 states, 1 action, γ 0.9, one-hot: (s=0, r=1, s'=0) and (s=1, r=-1, s'=1) -> [10, -10].
  const std::string samples = write_file("hand.jsonl",
                                         "{\"phi\": [[0, 1]], \"r\": 1, \"absorbing\": false, "
                                         "\"next\": [[[0, 1]]]}\n"
                                         "{\"phi\": [[1, 1]], \"r\": -1, \"next\": [[[1, 1]]]}\n");
  const std::string out = testing::TempDir() + "/hand-out.json";
  const Output o =
      run("lspi --format features --features 2 --actions 1 --samples " + samples + " --out " + out);
  ASSERT_EQ(o.code, 0) << o.out;
  const auto j = read_json(out);
  ASSERT_EQ(j["weights"].size(), 2u);
  EXPECT_NEAR(j["weights"][0].get<double>(), 10.0, 1e-9);
  EXPECT_NEAR(j["weights"][1].get<double>(), -10.0, 1e-9);
  EXPECT_TRUE(j["converged"].get<bool>());
  EXPECT_FALSE(j["weight_change"].empty());

  const std::string bad =
      write_file("bad.jsonl", "{\"phi\": [[5, 1]], \"r\": 1, \"absorbing\": true}\n");
  const Output e =
      run("lspi --format features --features 2 --actions 1 --samples " + bad + " --out " + out);
  EXPECT_EQ(e.code, 2);
  EXPECT_NE(e.out.find("line 1"), std::string::npos) << e.out;
}

TEST(Cli, TrainWritesAResultsFolderThatLspiAndEvaluateRead) {
  const std::string dir = testing::TempDir() + "/train-results";
  const std::string config = write_file(
      "small.json", R"({"seed": 4, "training": {"episodes_per_batch": 5, "max_batches": 2,
                        "max_iterations": 6}})");
  const Output o =
      run("train --out " + dir + " --overwrite --save-samples --threads 2 --config " + config);
  ASSERT_EQ(o.code, 0) << o.out;
  const auto policy = read_json(dir + "/policy.json");
  EXPECT_EQ(policy["format"], "activesense-policy");
  EXPECT_EQ(policy["policy_version"], 2);
  EXPECT_EQ(policy["weights"].size(), 324u);
  EXPECT_EQ(read_json(dir + "/config.json")["seed"], 4);
  EXPECT_EQ(read_json(dir + "/policies/policy-v1.json")["policy_version"], 1);
  std::ifstream curve(dir + "/learning_curve.csv");
  std::string line;
  int rows = 0;
  while (std::getline(curve, line)) ++rows;
  EXPECT_EQ(rows, 3);  // header + two batches
  const auto warm = read_json(dir + "/warm_start.json");
  EXPECT_EQ(warm["feature_count"], 324);

  // Refuses to overwrite results by accident.
  EXPECT_EQ(run("train --out " + dir + " --config " + config).code, 2);

  // The saved samples learn offline.
  const std::string offline = dir + "/offline.json";
  const Output l = run("lspi --samples " + dir + "/samples.jsonl --ridge 0.01 --out " + offline);
  ASSERT_EQ(l.code, 0) << l.out;
  const auto off = read_json(offline);
  EXPECT_EQ(off["weights"].size(), 324u);
  EXPECT_GT(off["lspi"]["samples"].get<int>(), 10);

  // The learned policy evaluates beside a baseline, under the robot protocol.
  const std::string eval = dir + "/eval.json";
  const Output e = run("evaluate --protocol robot --policies ball," + dir +
                       "/policy.json --profile --json " + eval);
  ASSERT_EQ(e.code, 0) << e.out;
  const auto ej = read_json(eval);
  ASSERT_EQ(ej["results"].size(), 2u);
  EXPECT_EQ(ej["results"][1]["summary"]["episodes"], 45);
  EXPECT_EQ(ej["results"][1]["episodes"]["seed"], ej["results"][0]["episodes"]["seed"]);
  EXPECT_EQ(ej["results"][1]["episodes"]["seed"].size(), 45u);
  EXPECT_EQ(ej["paired"][0]["episodes"], 45);
  EXPECT_FALSE(ej["results"][0].contains("opponent_profile"));

  // The opponent run warm-starts from it.
  const Output w = run("train --out " + dir + "-opp --overwrite --opponent --batches 1 --config " +
                       config + " --warm-start " + dir + "/warm_start.json");
  ASSERT_EQ(w.code, 0) << w.out;
  EXPECT_EQ(read_json(dir + "-opp/policy.json")["weights"].size(), 486u);
}

TEST(Cli, EvaluateListsEveryEpisodeAndPairsTheFirstPolicyWithTheOthers) {
  const std::string path = testing::TempDir() + "/paired.json";
  const Output o = run(
      "evaluate --policies pointing,ball,random --episodes 12 --seed 5 --threads 2 --json " + path);
  ASSERT_EQ(o.code, 0) << o.out;
  EXPECT_NE(o.out.find("paired differences on the same episodes"), std::string::npos) << o.out;
  const auto j = read_json(path);
  ASSERT_EQ(j["results"].size(), 3u);
  const auto& first = j["results"][0]["episodes"];
  for (const auto& r : j["results"]) {
    const auto& e = r["episodes"];
    ASSERT_EQ(e["seed"].size(), 12u) << r["policy"];
    EXPECT_EQ(e["seed"], first["seed"]) << r["policy"] << ": not the same episode seeds";
    EXPECT_EQ(e["outcome"].get<std::string>().size(), 12u);
    int goals = 0, lost = 0;
    double sum = 0;
    for (int i = 0; i < 12; ++i) {
      EXPECT_EQ(e["index"][i], i);
      goals += e["goal"][i].get<int>();
      lost += e["lost_ball"][i].get<int>();
      EXPECT_EQ(e["goal"][i] == 1, e["outcome"].get<std::string>()[i] == 'G');
      EXPECT_GT(e["decisions"][i].get<int>(), 0);
      sum += e["return"][i].get<double>();
    }
    EXPECT_EQ(goals, r["summary"]["goals"]) << r["policy"];
    EXPECT_EQ(lost, r["summary"]["lost_balls"]) << r["policy"];
    EXPECT_NEAR(sum / 12, r["summary"]["return_mean"].get<double>(), 1e-9) << r["policy"];
  }
  // Twelve different episodes, not one seed twelve times.
  std::set<std::uint64_t> seeds;
  for (const auto& s : first["seed"]) seeds.insert(s.get<std::uint64_t>());
  EXPECT_EQ(seeds.size(), 12u);
  // Pointing against ball and against random, counted again here from the episode columns.
  ASSERT_EQ(j["paired"].size(), 2u);
  for (int k = 0; k < 2; ++k) {
    const auto& p = j["paired"][k];
    const auto& b = j["results"][k + 1]["episodes"];
    EXPECT_EQ(p["a"], "pointing");
    EXPECT_EQ(p["b"], j["results"][k + 1]["policy"]);
    int a_only = 0, b_only = 0;
    double diff = 0;
    for (int i = 0; i < 12; ++i) {
      a_only += first["goal"][i] == 1 && b["goal"][i] == 0;
      b_only += b["goal"][i] == 1 && first["goal"][i] == 0;
      diff += first["return"][i].get<double>() - b["return"][i].get<double>();
    }
    EXPECT_EQ(p["goals"]["a_only"], a_only);
    EXPECT_EQ(p["goals"]["b_only"], b_only);
    EXPECT_NEAR(p["return_difference"]["mean"].get<double>(), diff / 12, 1e-9);
    const double pv = p["return_difference"]["p"].get<double>();
    EXPECT_TRUE(pv >= 0.0 && pv <= 1.0) << pv;
  }
  // One policy: nothing to pair, no paired table.
  const Output one = run("evaluate --policies ball --episodes 2 --json " + path);
  ASSERT_EQ(one.code, 0) << one.out;
  EXPECT_EQ(one.out.find("paired differences"), std::string::npos);
  EXPECT_TRUE(read_json(path)["paired"].empty());
}

TEST(Cli, EvaluateWithTheOpponentProfilesTheLooksByOpponentDistance) {
  const std::string path = testing::TempDir() + "/opponent.json";
  const Output o =
      run("evaluate --opponent --policies ball,pointing --episodes 4 --threads 2 "
          "--json " +
          path);
  ASSERT_EQ(o.code, 0) << o.out;
  const auto j = read_json(path);
  long decisions = 0, recorded = 0;
  const auto& r = j["results"][0];
  ASSERT_TRUE(r.contains("opponent_profile")) << r.dump().substr(0, 300);
  ASSERT_EQ(r["opponent_profile"]["all"].size(), 5u);
  for (const auto& bin : r["opponent_profile"]["all"])
    for (const auto& [action, n] : bin["actions"].items()) decisions += n.get<long>();
  for (const auto& d : r["episodes"]["decisions"]) recorded += d.get<long>();
  EXPECT_EQ(decisions, recorded);
  // The decisions before the opponent's kick are a part of those near the ball.
  long near = 0, before_kick = 0;
  for (const auto& bin : r["opponent_profile"]["near_ball"])
    for (const auto& [action, n] : bin["actions"].items()) near += n.get<long>();
  for (const auto& bin : r["opponent_profile"]["near_ball_before_kick"])
    for (const auto& [action, n] : bin["actions"].items()) before_kick += n.get<long>();
  EXPECT_LE(before_kick, near);
  EXPECT_GT(before_kick, 0);
  // always-ball looks at the ball in every bin.
  for (const auto& bin : r["opponent_profile"]["all"])
    for (const auto& [action, n] : bin["actions"].items())
      if (action != "ball") {
        EXPECT_EQ(n, 0) << action;
      }
}

TEST(Cli, TuneBaselineKeepsTheBestSetting) {
  const std::string out = testing::TempDir() + "/tune.json";
  const Output o =
      run("tune-baseline --strategy pointing --values 0.5,1.5 --episodes 20 --out " + out);
  ASSERT_EQ(o.code, 0) << o.out;
  const auto j = read_json(out);
  ASSERT_EQ(j["points"].size(), 2u);
  const double r0 = j["points"][0]["summary"]["return_mean"].get<double>();
  const double r1 = j["points"][1]["summary"]["return_mean"].get<double>();
  EXPECT_EQ(j["tuned"]["pointing"]["goal_bearing_entropy_threshold"].get<double>(),
            r1 > r0 ? 1.5 : 0.5);
  const Output e = run("evaluate --policies pointing --episodes 20 --seed 1001 --tuned " + out);
  ASSERT_EQ(e.code, 0) << e.out;
}

// One hostile input to the real binary: its exit code and a phrase its message must contain.
struct BadInput {
  std::string args;
  int code;
  std::string message;
};

void expect_refused(const std::vector<BadInput>& cases) {
  for (const auto& c : cases) {
    const Output o = run(c.args);
    EXPECT_EQ(o.code, c.code) << c.args << ": " << o.out;
    EXPECT_NE(o.out.find(c.message), std::string::npos) << c.args << ": " << o.out;
  }
}

TEST(CliBadInput, NumbersInFlagsMustBePlainFiniteDecimals) {
  expect_refused({
      {"simulate --threshold nan", 2, "--threshold must be a number between 0 and 100, got 'nan'"},
      {"simulate --threshold inf", 2, "got 'inf'"},
      {"simulate --threshold 1e999", 2, "got '1e999' (out of range)"},
      {"simulate --threshold 0x1p3", 2, "got '0x1p3'"},
      {"simulate --threshold +1", 2, "got '+1'"},
      {"simulate --threshold 1abc", 2, "got '1abc'"},
      {"simulate --episodes -1", 2, "--episodes must be a number between 1 and 10000000"},
      {"simulate --seed 1.5", 2, "--seed must be a number"},
      {"lspi --samples x --out y --gamma nan", 2, "--gamma must be a number"},
      {"tune-baseline --strategy pointing --values 1,nan", 2, "--values must be a number"},
      {"train --out /tmp/x --batches 1e3", 2, "--batches must be a number"},
  });
}

TEST(CliBadInput, ConfigurationsAreCheckedAcrossFields) {
  const std::string far =
      write_file("far.json", R"({"world": {"ball_start_min_robot_distance_cm": 500}})");
  const std::string minmax = write_file("minmax.json", R"({"world": {"min_range_cm": 700}})");
  const std::string memory = write_file(
      "memory.json", R"({"training": {"episodes_per_batch": 1000000, "max_batches": 100}})");
  const std::string name5 = write_file("name5.json", R"({"name": 5})");
  const std::string truncated = write_file("truncated.json", R"({"world": {"field_len)");
  const std::string empty = write_file("empty.json", "");
  const std::string garbage = write_file("garbage.json", std::string("\x7f\x45\x4c\x46\xff", 5));
  const std::string overflow = write_file("overflow.json", R"({"seed": 1e999})");
  expect_refused({
      // Once looped for ever placing the ball.
      {"simulate --episodes 1 --config " + far, 2,
       "world.ball_start_min_robot_distance_cm (500) must be at most"},
      {"train --out " + testing::TempDir() + "/far --config " + far, 2,
       "world.ball_start_min_robot_distance_cm (500)"},
      {"evaluate --episodes 2 --config " + minmax, 2,
       "world.min_range_cm (700) must be below world.max_range_cm (600)"},
      {"train --out " + testing::TempDir() + "/mem --config " + memory, 2,
       "of samples, more than the 8 GiB an experiment may hold"},
      {"train --out " + testing::TempDir() + "/mem --batches 100000", 2,
       "training.max_batches (100000)"},
      {"simulate --episodes 10000000", 2, "of episode results, more than the 8 GiB"},
      {"simulate --config " + name5, 2, "name must be a non-empty string"},
      {"tune-baseline --strategy pointing --config " + truncated, 2, "is not valid JSON"},
      {"simulate --config " + empty, 2, "is empty"},
      {"simulate --config " + garbage, 2, "is not valid JSON"},
      {"simulate --config " + overflow, 2, "number overflow"},
      {"simulate --config " + testing::TempDir(), 2, "is a directory, not a file"},
      {"simulate --config /dev/null", 2, "is empty"},
      {"simulate --config /dev/zero", 2, "is larger than 64 MiB"},
  });
}

TEST(CliBadInput, ServiceFlagsRefuseNanAndBadConfigurationFiles) {
  // --worker-timeout-s nan once made a learner that never handed out work.
  const std::string garbage = write_file("service.json", std::string("\x7f\x45\x4c\x46", 4));
  const std::string settings = write_file("service-settings.json", R"({"domain": "nan"})");
  const std::string huge_dds =
      write_file("huge-cyclone.xml", "<CycloneDDS>" + std::string(2 << 20, ' ') + "</CycloneDDS>");
  for (const auto& [binary, args, message] : std::vector<std::array<std::string, 3>>{
           {ACTIVESENSE_LEARNER, "--worker-timeout-s nan",
            "--worker-timeout-s must be a number between 0.001 and 1000000, got 'nan'"},
           {ACTIVESENSE_LEARNER, "--lease-s inf", "--lease-s must be a number"},
           {ACTIVESENSE_LEARNER, "--config " + testing::TempDir(), "is a directory, not a file"},
           {ACTIVESENSE_LEARNER, "--config " + garbage, "is not valid JSON"},
           {ACTIVESENSE_WORKER, "--policy-wait-s nan", "--policy-wait-s must be a number"},
           {ACTIVESENSE_WORKER, "--config " + settings, "--domain must be a number"},
           {ACTIVESENSE_WORKER, "--dds-config /nonexistent/unicast.xml", "is not a file"},
           {ACTIVESENSE_WORKER, "--dds-config " + testing::TempDir(), "is not a file"},
           {ACTIVESENSE_LEARNER, "--dds-config a,b.xml", "must not contain a comma"},
           {ACTIVESENSE_LEARNER, "--dds-config=", "--dds-config must not be empty"},
           {ACTIVESENSE_WORKER, "--dds-config " + huge_dds, "is larger than 1 MiB"},
           // Cyclone would bind both interfaces (review of #16).
           {ACTIVESENSE_LEARNER, "--interface lo --dds-config " + huge_dds,
            "--interface and --dds-config together"},
           {ACTIVESENSE_API, "--interface lo --dds-config " + huge_dds,
            "--interface and --dds-config together"},
           // Pasted into Cyclone's XML: markup, quotes and paths are refused naming the flag.
           {ACTIVESENSE_WORKER, "--interface 'lo\"/><Peers>'", "--interface: interface 'lo\""},
           {ACTIVESENSE_LEARNER, "--interface '<lo>'", "--interface: interface '<lo>'"},
           {ACTIVESENSE_WORKER, "--interface ../lo", "is not an interface name or address"},
           {ACTIVESENSE_WORKER, "--interface " + std::string(65, 'e'),
            "is not an interface name or address"},
           {ACTIVESENSE_WORKER, "--peers 'a\"b'", "--peers: peer 'a\"b'"},
           {ACTIVESENSE_LEARNER, "--peers 'localhost,<x/>'", "--peers: peer '<x/>'"},
           {ACTIVESENSE_API, "--peers ../etc", "--peers: peer '../etc'"},
           {ACTIVESENSE_WORKER, "--peers host:0", "--peers: peer 'host:0'"},
           {ACTIVESENSE_WORKER, "--peers host:65536", "--peers: peer 'host:65536'"},
           {ACTIVESENSE_WORKER, "--peers host:7400x", "--peers: peer 'host:7400x'"},
           {ACTIVESENSE_WORKER, "--peers '[::1'", "--peers: peer '[::1'"},
           {ACTIVESENSE_WORKER, "--peers '[::1]x'", "--peers: peer '[::1]x'"},
           {ACTIVESENSE_WORKER, "--peers '[zz::1]'", "--peers: peer '[zz::1]'"},
       }) {
    const Output o = run_binary(binary, args);
    EXPECT_EQ(o.code, 2) << binary << " " << args << ": " << o.out;
    EXPECT_NE(o.out.find(message), std::string::npos) << binary << " " << args << ": " << o.out;
  }
}

// The API checks its DDS configuration before it creates its database: a file Cyclone refuses is
// the operator's bad input (exit 2), and no database is left behind (review of #16). Domain 101;
// no traffic (Cyclone refuses the file before it opens a socket).
TEST(CliBadInput, TheApiRefusesAnUnusableCycloneFileBeforeItCreatesItsDatabase) {
  const std::string bad =
      write_file("api-bad-cyclone.xml",
                 "<CycloneDDS><Domain id=\"any\"><Bogus>1</Bogus></Domain></CycloneDDS>");
  const std::string db = testing::TempDir() + "/api-bad-cyclone.sqlite";
  std::filesystem::remove(db);
  std::filesystem::remove(db + ".lock");
  const Output o = run_binary(
      ACTIVESENSE_API, "--listen 127.0.0.1:0 --domain 101 --db " + db + " --dds-config " + bad);
  EXPECT_EQ(o.code, 2) << o.out;
  EXPECT_NE(o.out.find(bad), std::string::npos) << o.out;
  EXPECT_FALSE(std::filesystem::exists(db)) << o.out;
  EXPECT_FALSE(std::filesystem::exists(db + ".lock")) << o.out;
}

TEST(CliBadInput, PolicyTunedAndWarmStartFiles) {
  const std::string exp5 = write_file(
      "exp5.json", R"({"format": "activesense-policy", "format_version": 1, "experiment": 5})");
  const std::string version =
      write_file("version.json", R"({"format": "activesense-policy", "format_version": "one"})");
  const std::string not_policy = write_file("not-policy.json", R"({"weights": [1, 2]})");
  const std::string trunc = write_file("trunc-policy.json", R"({"format": "activesense-pol)");
  const std::string tuned = write_file("tuned.json", R"({"tuned": {"pointing": 5}})");
  const std::string warm =
      write_file("warm.json", R"({"format": "activesense-warm-start", "format_version": 1,
                      "opponent": false, "feature_count": 5})");
  expect_refused({
      {"simulate --episodes 1 --policy " + exp5, 2, "experiment must be a string"},
      {"evaluate --episodes 1 --policies ball," + version, 2,
       "format_version must be a whole number"},
      {"evaluate --episodes 1 --policies " + not_policy, 2, "not an activesense policy file"},
      {"evaluate --episodes 1 --policies " + trunc, 2, "is not valid JSON"},
      {"evaluate --episodes 1 --tuned " + tuned, 2, "pointing must be an object"},
      {"evaluate --episodes 1 --tuned " + testing::TempDir(), 2, "is a directory, not a file"},
      {"train --out " + testing::TempDir() + "/warm --warm-start " + warm, 2,
       "warm start has 5 features"},
      {"train --out " + testing::TempDir() + "/warm --warm-start " + testing::TempDir(), 2,
       "is a directory, not a file"},
  });
}

TEST(CliBadInput, SampleFilesAndTheirSizes) {
  const std::string state =
      R"({"ball_distance_cm": 50, "ball_bearing_rad": 0, "goal_bearing_rad": 0,
          "robot_entropy": 1, "ball_entropy": 1, "goal_bearing_entropy": 1, "pan_rad": 0,
          "target_pan_rad": [0, 0, 0, 0, 0, 0, 0, 0, 0]})";
  auto one_line = [](std::string text) {
    for (char& ch : text)
      if (ch == '\n') ch = ' ';
    return text + "\n";
  };
  const std::string action5 = write_file(
      "a5.jsonl", one_line(R"({"s": )" + state + R"(, "a": 5, "r": 0, "absorbing": true})"));
  const std::string huge_r = write_file(
      "r.jsonl",
      one_line(R"({"s": )" + state + R"(, "a": "ball", "r": 1e300, "absorbing": true})"));
  const std::string huge_phi =
      write_file("phi.jsonl", R"({"phi": [[0, 1e300]], "r": 0, "absorbing": true})"
                              "\n");
  const std::string garbage = write_file("garbage.jsonl", std::string("\x89PNG\r\n\x1a\n", 8));
  const std::string nul_line =
      write_file("nul.jsonl", "{\"phi\": [[0, 1]], \"r\": 0, \"absorbing\": true}" +
                                  std::string(1, '\0') + "junk\n");
  const std::string out = testing::TempDir() + "/lspi-out.json";
  // A flag of the featurized format with a bad value, on an otherwise good command.
  const auto bad_features = [&](const std::string& flags, const std::string& message) {
    return BadInput{"lspi --format features " + flags + " --samples " + huge_phi + " --out " + out,
                    2, message};
  };
  expect_refused({
      {"lspi --samples " + action5 + " --out " + out, 2,
       "sample line 1: \"a\" must be an action name"},
      {"lspi --samples " + huge_r + " --out " + out, 2, "\"r\" must be a finite number"},
      {"lspi --format features --features 2 --actions 1 --samples " + huge_phi + " --out " + out, 2,
       "phi values must be finite and at most 1e6"},
      {"lspi --samples " + garbage + " --out " + out, 2, "sample line 1: not valid JSON"},
      {"lspi --samples " + testing::TempDir() + " --out " + out, 2, "is a directory, not a file"},
      // Once inside the allowed range and killed by bad_alloc (exit 134).
      {"lspi --format features --features 1000000 --actions 2 --samples " + huge_phi + " --out " +
           out,
       2, "--features 1000000 needs 6 matrices of 1000000 x 1000000 doubles"},
      bad_features("--features abc --actions 1",
                   "--features must be a number between 1 and 1000000"),
      bad_features("--features -1 --actions 1", "got '-1'"),
      bad_features("--features 1e3 --actions 1", "got '1e3'"),
      bad_features("--features 2 --actions 257", "--actions must be a number between 1 and 256"),
      bad_features("--features 2 --actions nan", "got 'nan'"),
      bad_features("--features 2", "--format features needs --features K and --actions M"),
      // nlohmann-json ends its input at a NUL byte: the junk after one passed unread before.
      {"lspi --format features --features 2 --actions 1 --samples " + nul_line + " --out " + out, 2,
       "sample line 1: holds a NUL byte (not a line of text)"},
  });
}

TEST(CliBadInput, OutputsThatCannotBeWrittenAreRefusedBeforeAnyWork) {
  const std::string samples =
      write_file("ok.jsonl", R"({"phi": [[0, 1]], "r": 1, "absorbing": true})"
                             "\n");
  expect_refused({
      {"simulate --episodes 1 --trace /proc/x", 2, "--trace /proc/x cannot be written"},
      {"lspi --format features --features 1 --actions 1 --samples " + samples + " --out /proc/x", 2,
       "--out /proc/x cannot be written"},
      {"lspi --format features --features 1 --actions 1 --samples " + samples + " --out " +
           testing::TempDir(),
       2, "is a directory, not a file"},
      {"evaluate --episodes 1 --json /nonexistent/dir/e.json", 2,
       "directory /nonexistent/dir does not exist"},
      {"tune-baseline --strategy pointing --out /proc/x", 2, "--out /proc/x cannot be written"},
      {"train --out /proc/x", 2, "--out: cannot create /proc/x"},
      {"train --out " + samples, 2, "is a file, not a directory"},
  });
  EXPECT_FALSE(std::ifstream("/proc/x"));
}

}  // namespace
