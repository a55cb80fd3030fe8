// The distributed service through real processes on loopback: activesense-learner and
// activesense-worker started as processes, Cyclone DDS on lo, the learner's SQLite store read
// back. Each test uses its own DDS domain so tests can run side by side.
#include <cmath>

#include "service_harness.hpp"

namespace activesense {
namespace {

using namespace service_test;

constexpr const char* kSmall =
    R"({"evaluation": {"enabled": false},
        "name": "dist", "seed": 4, "training": {"episodes_per_batch": 6, "max_batches": 3,
        "max_iterations": 8}})";

TEST(Distributed, OneAndThreeWorkersEndWithTheWeightsOfTrain) {
  Fixture f("workers", 111);
  const std::string config = f.write("small.json", kSmall);
  const auto expected = train_weights(f, config);
  ASSERT_EQ(expected.size(), 324u);
  for (int workers : {1, 3}) {
    const std::string state = numbered("state", workers);
    auto learner = f.learner(config, state);
    std::vector<std::unique_ptr<Process>> ws;
    for (int i = 0; i < workers; ++i) ws.push_back(f.worker(numbered("w", i)));
    ASSERT_EQ(learner->wait(120), 0) << f.log("learner.log");
    EXPECT_EQ(weights_of(f.path(state + "/experiments/dist/policy.json")), expected)
        << workers << " workers";
    expect_every_index_once(stored_episodes(f.path(state + "/samples.sqlite"), "dist"), 18);
    // Episodes that crossed from the workers' processes were read in place from Cyclone's
    // serialised samples: the learner says so when it had to have Cyclone deserialise any.
    EXPECT_EQ(f.log("learner.log").find("deserialised by Cyclone"), std::string::npos)
        << f.log("learner.log");
    // The learner's CPU by stage (scripts/bench_scale reads it): every stage ran, and the parts
    // fit inside the main thread, the main thread inside the process.
    const auto cpu = status_of(f, state, "dist")["learner_cpu_s"];
    ASSERT_TRUE(cpu.is_object()) << status_of(f, state, "dist").dump();
    for (const char* stage : {"store", "commit", "batch"})
      EXPECT_GT(cpu[stage].get<double>(), 0) << stage << ": " << cpu.dump();
    EXPECT_LE(cpu["store"].get<double>() + cpu["commit"].get<double>() +
                  cpu["batch_main_thread"].get<double>(),
              cpu["main_thread"].get<double>())
        << cpu.dump();
    EXPECT_LE(cpu["batch_main_thread"].get<double>(), cpu["batch"].get<double>()) << cpu.dump();
    EXPECT_LE(cpu["main_thread"].get<double>() + cpu["batch"].get<double>() -
                  cpu["batch_main_thread"].get<double>(),
              cpu["process"].get<double>())
        << cpu.dump();
    if (workers == 3) {
      std::set<std::string> who;
      for (const auto& [i, w] : stored_episodes(f.path(state + "/samples.sqlite"), "dist"))
        who.insert(w);
      EXPECT_GE(who.size(), 2u) << "work was spread over the workers";
    }
  }
}

TEST(Distributed, AWorkerKilledMidBatchCostsOnlyTime) {
  Fixture f("killworker", 112);
  const std::string config = f.write("c.json", R"({"evaluation": {"enabled": false},
        "name": "kw", "seed": 5, "training": {"episodes_per_batch": 10,
                    "max_batches": 2, "max_iterations": 6}})");
  auto learner = f.learner(config, "state", {"--episodes-per-order", "1"});
  auto victim = f.worker("victim");
  auto survivor = f.worker("survivor");
  ASSERT_TRUE(wait_status(f, "state", "kw", [](const nlohmann::json& s) {
    return s["episodes_stored"].get<int>() >= 3;
  })) << f.log("learner.log");
  victim->kill9();
  ASSERT_EQ(learner->wait(120), 0) << f.log("learner.log");
  EXPECT_EQ(status_of(f, "state", "kw")["state"], "SUCCEEDED");
  expect_every_index_once(stored_episodes(f.path("state/samples.sqlite"), "kw"), 20);
}

TEST(Distributed, ALearnerKilledAndRestartedEndsWithTheSameWeights) {
  Fixture f("killlearner", 113);
  const std::string config = f.write("c.json", R"({"evaluation": {"enabled": false},
        "name": "kl", "seed": 6, "training": {"episodes_per_batch": 6,
                    "max_batches": 4, "max_iterations": 6}})");
  const auto expected = train_weights(f, config);
  auto w1 = f.worker("a");
  auto w2 = f.worker("b");
  {
    auto learner = f.learner(config, "state");
    ASSERT_TRUE(wait_status(f, "state", "kl", [](const nlohmann::json& s) {
      return s["batches_done"].get<int>() >= 1 && s["episodes_stored"].get<int>() >= 8;
    })) << f.log("learner.log");
    learner->kill9();
  }
  auto again = f.learner("", "state");  // resumes from its store; no experiment flag needed
  ASSERT_EQ(again->wait(120), 0) << f.log("learner.log");
  EXPECT_NE(f.log("learner.log").find("resuming experiment 'kl'"), std::string::npos);
  EXPECT_EQ(weights_of(f.path("state/experiments/kl/policy.json")), expected);
  expect_every_index_once(stored_episodes(f.path("state/samples.sqlite"), "kl"), 24);
}

TEST(Distributed, ALateWorkerGetsThePolicyAndContributes) {
  Fixture f("late", 114);
  const std::string config = f.write("c.json", R"({"evaluation": {"enabled": false},
        "name": "late", "seed": 7, "training": {"episodes_per_batch": 8,
                    "max_batches": 3, "max_iterations": 6}})");
  auto learner = f.learner(config, "state", {"--episodes-per-order", "1"});
  // The early worker leaves after the first batch, so only the late one can finish the run.
  Process early(ACTIVESENSE_WORKER, {"--domain", f.domain, "--id", "early", "--max-episodes", "8"},
                f.path("worker-early.log"));
  ASSERT_TRUE(wait_status(f, "state", "late", [](const nlohmann::json& s) {
    return s["batches_done"].get<int>() >= 1;
  })) << f.log("learner.log");
  auto late = f.worker("late");
  ASSERT_EQ(learner->wait(120), 0) << f.log("learner.log");
  int by_late = 0;
  for (const auto& [i, w] : stored_episodes(f.path("state/samples.sqlite"), "late"))
    by_late += w == "late";
  EXPECT_GT(by_late, 0) << f.log("worker-late.log");
}

TEST(Distributed, MalformedSamplesChangeNothingButTheRejectionCounter) {
  Fixture f("malformed", 115);
  const std::string config = f.write("small.json", kSmall);
  const auto expected = train_weights(f, config);
  auto learner = f.learner(config, "state");
  ASSERT_TRUE(wait_status(f, "state", "dist", [](const nlohmann::json& s) {
    return s["state"] == "RUNNING";
  })) << f.log("learner.log");

  dds::DomainOptions o;
  o.domain_id = 115;
  auto p = dds::Participant::create(o);
  ASSERT_TRUE(p) << p.error();
  auto w =
      dds::open_writer<activesense_msg_EpisodeResult>(*p.value(), wire::worker_partition("forger"));
  ASSERT_TRUE(w) << w.error();
  const auto deadline = Clock::now() + std::chrono::seconds(20);
  while (w->matched_readers() == 0 && Clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  ASSERT_GT(w->matched_readers(), 0);

  // A genuine-looking episode for index 0, then spoiled copies of it.
  EpisodeResult e;
  e.seed = 0;
  e.states.resize(3);
  e.actions = {SensingAction::kLookAtBall, SensingAction::kLookAtMarker1};
  e.rewards = {-0.05, -5.05};
  e.outcome = Outcome::kLostBall;
  const auto send = [&](auto spoil, const std::string& experiment) {
    wire::EpisodeMessage m;
    encode_episode({experiment, 0, "forger", 0}, e, m);
    spoil(m);
    ASSERT_TRUE(w->write(m.msg));
  };
  send([](wire::EpisodeMessage& m) { m.states[3] = std::nan(""); }, "dist");
  send([](wire::EpisodeMessage& m) { m.msg.state_width = 7; }, "dist");
  send([](wire::EpisodeMessage& m) { m.msg.rewards._length = 1; }, "dist");
  send([](wire::EpisodeMessage& m) { m.actions[0] = 42; }, "dist");
  send([](wire::EpisodeMessage&) {}, "dist");  // wrong seed for index 0
  send([](wire::EpisodeMessage&) {}, "no-such-experiment");
  ASSERT_TRUE(w->wait_for_acks(10.0));
  ASSERT_TRUE(wait_status(f, "state", "dist", [](const nlohmann::json& s) {
    return s["rejected_samples"].get<int>() >= 5 &&
           s["rejected_unknown_experiment"].get<int>() >= 1;
  })) << f.log("learner.log");
  const auto s = status_of(f, "state", "dist");
  EXPECT_EQ(s["rejected_samples"], 5);
  EXPECT_EQ(s["episodes_stored"], 0);
  EXPECT_EQ(s["policy_version"], 0);
  EXPECT_TRUE(stored_episodes(f.path("state/samples.sqlite"), "dist").empty());

  // The experiment then runs as if nothing had happened.
  auto worker = f.worker("honest");
  ASSERT_EQ(learner->wait(120), 0) << f.log("learner.log");
  EXPECT_EQ(weights_of(f.path("state/experiments/dist/policy.json")), expected);
}

TEST(Distributed, ServicesExplainThemselvesAndRejectBadFlags) {
  Fixture f("flags", 116);
  for (const char* bin : {ACTIVESENSE_LEARNER, ACTIVESENSE_WORKER}) {
    Process help(bin, {"--help"}, f.path("help.log"));
    EXPECT_EQ(help.wait(20), 0);
    Process bad(bin, {"--domain", "9999"}, f.path("bad.log"));
    EXPECT_EQ(bad.wait(20), 2);
  }
  EXPECT_NE(f.log("help.log").find("--interface"), std::string::npos);
  EXPECT_NE(f.log("help.log").find("--dds-write-window"), std::string::npos);
  for (const char* bin : {ACTIVESENSE_LEARNER, ACTIVESENSE_WORKER}) {
    Process tiny(bin, {"--domain", "116", "--dds-write-window", "10"}, f.path("tiny.log"));
    EXPECT_EQ(tiny.wait(20), 2);
    EXPECT_NE(f.log("tiny.log").find("dds-write-window"), std::string::npos) << f.log("tiny.log");
  }
  const std::string bad_config = f.write("bad-service.json", R"({"domain": 116, "colour": "red"})");
  for (const char* bin : {ACTIVESENSE_LEARNER, ACTIVESENSE_WORKER}) {
    Process p(bin, {"--config", bad_config}, f.path("bad-config.log"));
    EXPECT_EQ(p.wait(20), 2);
  }
  EXPECT_NE(f.log("bad-config.log").find("unknown setting colour"), std::string::npos);
  Process submit(ACTIVESENSE_CLI, {"submit-dds", "/nonexistent.json"}, f.path("submit.log"));
  EXPECT_EQ(submit.wait(20), 2);
  // Flags may come before the configuration; with no learner on the domain it gives up clearly.
  const std::string config = f.write("small.json", kSmall);
  Process lonely(ACTIVESENSE_CLI, {"submit-dds", "--domain", "116", "--timeout", "0.5", config},
                 f.path("lonely.log"));
  EXPECT_EQ(lonely.wait(30), 1);
  EXPECT_NE(f.log("lonely.log").find("no learner"), std::string::npos) << f.log("lonely.log");
}

}  // namespace
}  // namespace activesense
