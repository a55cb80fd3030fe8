// An experiment is the whole protocol: after training, the learner runs phase tuning and phase
// evaluation as work orders on real worker processes (Cyclone DDS on loopback, DDS domains
// 175-177), and the results it publishes equal what `activesense tune-baseline` and `activesense
// evaluate` give in process on the same seeds and settings, bit for bit on returns: with one
// worker, with two, and with a learner killed (SIGKILL) in the evaluation phase and restarted.
// Forged evaluation episodes are rejected with the reason and counted, never stored (domain 179).
#include <sqlite3.h>

#include "episode/batch.hpp"
#include "service_harness.hpp"
#include "wire/messages.hpp"

namespace activesense {
namespace {

using namespace service_test;

// Tiny: two batches of three, one baseline with two candidates, three strategies evaluated.
constexpr const char* kConfig =
    R"({"name": "ev", "seed": 4, "training": {"episodes_per_batch": 3, "max_batches": 2,
        "max_iterations": 6}, "episode": {"time_limit_s": 20},
        "evaluation": {"tuning_episodes": 3, "evaluation_episodes": 4, "baselines": ["pointing"],
                       "tuning_values": [0.5, 1.5], "also": ["ball"]}})";

nlohmann::json without_transitions(nlohmann::json summary) {
  summary.erase("transitions");
  return summary;
}

// What the in-process commands give: the sweep of tune-baseline and the table of evaluate (the
// learned policy being the learner's final policy file).
struct InProcess {
  nlohmann::json tuned, evaluated;
};
InProcess in_process(const Fixture& f, const std::string& config, const std::string& policy) {
  InProcess out;
  Process tune(ACTIVESENSE_CLI,
               {"tune-baseline", "--strategy", "pointing", "--values", "0.5,1.5", "--episodes", "3",
                "--seed", "1001", "--config", config, "--out", f.path("tuned.json")},
               f.path("tune.log"));
  EXPECT_EQ(tune.wait(120), 0) << f.log("tune.log");
  out.tuned = read_json(f.path("tuned.json"));
  Process evaluate(ACTIVESENSE_CLI,
                   {"evaluate", "--episodes", "4", "--seed", "2001", "--config", config,
                    "--policies", policy + ",pointing,ball", "--tuned", f.path("tuned.json"),
                    "--json", f.path("evaluated.json")},
                   f.path("evaluate.log"));
  EXPECT_EQ(evaluate.wait(120), 0) << f.log("evaluate.log");
  out.evaluated = read_json(f.path("evaluated.json"));
  return out;
}

void expect_same_results(const nlohmann::json& results, const InProcess& expected) {
  ASSERT_TRUE(results.is_object()) << results;
  ASSERT_TRUE(expected.tuned.is_object() && expected.evaluated.is_object());
  ASSERT_EQ(results["tuning"].size(), 1u);
  const auto& sweep = results["tuning"][0];
  EXPECT_EQ(sweep["strategy"], "pointing");
  ASSERT_EQ(sweep["points"].size(), expected.tuned["points"].size());
  for (std::size_t i = 0; i < sweep["points"].size(); ++i) {
    EXPECT_EQ(sweep["points"][i]["params"], expected.tuned["points"][i]["params"]);
    EXPECT_EQ(sweep["points"][i]["summary"],
              without_transitions(expected.tuned["points"][i]["summary"]))
        << "tuning point " << i;
  }
  EXPECT_EQ(sweep["points"][sweep["best"].get<int>()]["params"], expected.tuned["tuned"]);
  const std::vector<std::string> names = {"learned", "pointing", "ball"};
  ASSERT_EQ(results["evaluation"].size(), names.size());
  ASSERT_EQ(expected.evaluated["results"].size(), names.size());
  for (std::size_t i = 0; i < names.size(); ++i) {
    EXPECT_EQ(results["evaluation"][i]["policy"], names[i]);
    // JSON numbers compare as doubles: equal here is equal to the bit.
    EXPECT_EQ(results["evaluation"][i]["summary"],
              without_transitions(expected.evaluated["results"][i]["summary"]))
        << names[i];
  }
  ASSERT_EQ(results["paired"].size(), 2u);
  EXPECT_EQ(results["paired"][0]["a"], "learned");
  EXPECT_EQ(results["paired"][0]["b"], "pointing");
  EXPECT_EQ(results["paired"][1]["b"], "ball");
  EXPECT_EQ(results["paired"][0]["episodes"], 4);
  const double learned = results["evaluation"][0]["summary"]["return_mean"].get<double>();
  const double ball = results["evaluation"][2]["summary"]["return_mean"].get<double>();
  EXPECT_NEAR(results["paired"][1]["return_difference"]["mean"].get<double>(), learned - ball,
              1e-9);
}

// The Evaluations the learner publishes, read from before it starts (a learner that exits takes
// its samples with it).
class EvaluationReader {
 public:
  explicit EvaluationReader(int domain_id) {
    dds::DomainOptions o;
    o.domain_id = static_cast<std::uint32_t>(domain_id);
    auto p = dds::Participant::create(o);
    EXPECT_TRUE(p) << p.error();
    participant_ = std::move(p.value());
    auto r = dds::open_reader<activesense_msg_Evaluation>(*participant_);
    auto st = dds::open_reader<activesense_msg_ExperimentStatus>(*participant_);
    EXPECT_TRUE(r && st);
    reader_ = std::move(r.value());
    statuses_ = std::move(st.value());
  }
  // Waits for the process to exit, noting every distinct (phase, done, total) of its statuses.
  int wait(Process& p, double seconds) {
    const auto end = Clock::now() + std::chrono::duration<double>(seconds);
    int rc = -1;
    while (Clock::now() < end && (rc = p.wait(0.005)) == -1) take_statuses();
    take_statuses();
    return rc;
  }
  struct Progress {
    std::string phase;
    std::uint64_t done, total;
    bool operator==(const Progress&) const = default;
  };
  const std::vector<Progress>& progress() const { return progress_; }
  // The results of `id`, or null after a timeout.
  nlohmann::json results(const std::string& id, double seconds = 10) {
    const auto end = Clock::now() + std::chrono::duration<double>(seconds);
    while (Clock::now() < end) {
      reader_.take([&](const activesense_msg_Evaluation& m) {
        auto e = wire::decode_evaluation(m);
        EXPECT_TRUE(e) << e.error();
        if (e) seen_[e->experiment.str()] = nlohmann::json::parse(e->results_json);
      });
      if (seen_.count(id)) return seen_[id];
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return nullptr;
  }

 private:
  void take_statuses() {
    statuses_.take([&](const activesense_msg_ExperimentStatus& m) {
      auto st = wire::decode_status(m);
      EXPECT_TRUE(st) << st.error();
      if (!st) return;
      EXPECT_LE(st->phase_episodes_done, st->phase_episodes_total);
      const Progress now{std::string(wire::phase_name(st->phase)), st->phase_episodes_done,
                         st->phase_episodes_total};
      if (progress_.empty() || !(progress_.back() == now)) progress_.push_back(now);
    });
  }
  std::unique_ptr<dds::Participant> participant_;
  dds::Reader<activesense_msg_Evaluation> reader_;
  dds::Reader<activesense_msg_ExperimentStatus> statuses_;
  std::vector<Progress> progress_;
  std::map<std::string, nlohmann::json> seen_;
};

// Rows of the learner's evaluation store for tasks at or above `first_task`.
long evaluation_rows(const Fixture& f, const std::string& state, int first_task) {
  sqlite3* db = nullptr;
  long n = -1;
  if (sqlite3_open_v2(f.path(state + "/evaluation.sqlite").c_str(), &db, SQLITE_OPEN_READONLY,
                      nullptr) == SQLITE_OK) {
    sqlite3_stmt* s = nullptr;
    if (sqlite3_prepare_v2(db, "SELECT count(*) FROM evaluation_episodes WHERE task >= ?;", -1, &s,
                           nullptr) == SQLITE_OK) {
      sqlite3_bind_int(s, 1, first_task);
      if (sqlite3_step(s) == SQLITE_ROW) n = sqlite3_column_int64(s, 0);
    }
    sqlite3_finalize(s);
  }
  sqlite3_close(db);
  return n;
}

TEST(EvaluationPhase, OneAndTwoWorkersGiveTheInProcessResults) {
  Fixture f("evaluation", 175);
  const std::string config = f.write("ev.json", kConfig);
  InProcess expected;
  for (int workers : {1, 2}) {
    const std::string state = numbered("state", workers);
    EvaluationReader published(175);
    auto learner = f.learner(config, state);
    std::vector<std::unique_ptr<Process>> ws;
    for (int i = 0; i < workers; ++i) ws.push_back(f.worker(numbered("w", i)));
    ASSERT_EQ(published.wait(*learner, 180), 0) << f.log("learner.log");
    EXPECT_EQ(status_of(f, state, "ev")["state"], "SUCCEEDED") << f.log("learner.log");
    // The statuses went through the phases in order, each counting up to its total.
    std::vector<std::string> phases;
    for (const auto& p : published.progress()) {
      if (phases.empty() || phases.back() != p.phase) phases.push_back(p.phase);
      if (p.phase == "tuning") {
        EXPECT_EQ(p.total, 6u);
      } else if (p.phase == "evaluation") {
        EXPECT_EQ(p.total, 12u);
      }
    }
    // In order, each once, ending done. The status topic keeps the latest status only, so a phase
    // as short as this tuning (6 episodes, quick with the filter over particles) can be replaced
    // before the reader takes it: seen in order, not necessarily each (the stored rows below show
    // that the tuning ran).
    const std::vector<std::string> order = {"training", "tuning", "evaluation", "done"};
    std::size_t at = 0;
    for (const std::string& p : phases) {
      while (at < order.size() && order[at] != p) ++at;
      EXPECT_LT(at, order.size()) << "phase '" << p << "' out of order";
    }
    ASSERT_FALSE(phases.empty());
    EXPECT_EQ(phases.back(), "done");
    const std::string policy = f.path(state + "/experiments/ev/policy.json");
    if (workers == 1) expected = in_process(f, config, policy);
    const auto results = read_json(f.path(state + "/experiments/ev/evaluation.json"));
    expect_same_results(results, expected);
    EXPECT_EQ(published.results("ev"), results);
    // Every evaluation episode stored once: 2 x 3 tuning, 3 x 4 evaluation.
    EXPECT_EQ(evaluation_rows(f, state, 1), 6 + 12);
  }
}

TEST(EvaluationPhase, ALearnerKilledInTheEvaluationPhaseResumesIt) {
  Fixture f("evaluation-kill", 176);
  const std::string config = f.write("ev.json", kConfig);
  auto worker = f.worker("w");
  {
    auto learner = f.learner(config, "state", {"--episodes-per-order", "1"});
    // Tasks 1-2 are the tuning sweep; 3 and on the evaluation.
    const auto end = Clock::now() + std::chrono::seconds(180);
    while (evaluation_rows(f, "state", 3) < 1 && Clock::now() < end)
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    learner->kill9();
  }
  const long stored_at_kill = evaluation_rows(f, "state", 3);
  ASSERT_GE(stored_at_kill, 1) << f.log("learner.log");
  EXPECT_LT(stored_at_kill, 12) << "killed in the evaluation phase, not after it";
  auto again = f.learner("", "state");
  ASSERT_EQ(again->wait(180), 0) << f.log("learner.log");
  EXPECT_NE(f.log("learner.log").find("resuming experiment 'ev'"), std::string::npos);
  EXPECT_EQ(status_of(f, "state", "ev")["state"], "SUCCEEDED");
  const auto expected = in_process(f, config, f.path("state/experiments/ev/policy.json"));
  expect_same_results(read_json(f.path("state/experiments/ev/evaluation.json")), expected);
  EXPECT_EQ(evaluation_rows(f, "state", 1), 6 + 12);
}

TEST(EvaluationPhase, DisabledEndsRightAfterTraining) {
  Fixture f("evaluation-off", 177);
  const std::string config =
      f.write("off.json", R"({"name": "off", "seed": 2, "training": {"episodes_per_batch": 2,
                  "max_batches": 1, "max_iterations": 4}, "evaluation": {"enabled": false}})");
  auto learner = f.learner(config, "state");
  auto worker = f.worker("w");
  ASSERT_EQ(learner->wait(120), 0) << f.log("learner.log");
  EXPECT_EQ(status_of(f, "state", "off")["state"], "SUCCEEDED");
  EXPECT_FALSE(fs::exists(f.path("state/experiments/off/evaluation.json")));
  EXPECT_EQ(evaluation_rows(f, "state", 1), 0);
}

TEST(EvaluationPhase, ForgedEvaluationEpisodesAreRejectedAndStoreNothing) {
  Fixture f("evaluation-forged", 179);
  const std::string config =
      f.write("fg.json", R"({"name": "fg", "seed": 3, "training": {"episodes_per_batch": 2,
                 "max_batches": 1, "max_iterations": 4}, "episode": {"time_limit_s": 20},
                 "evaluation": {"tuning_episodes": 2, "evaluation_episodes": 2,
                                "baselines": ["pointing"], "tuning_values": [1], "also": []}})");
  auto learner = f.learner(config, "state");
  dds::DomainOptions o;
  o.domain_id = 179;
  auto p = dds::Participant::create(o);
  ASSERT_TRUE(p) << p.error();
  // In the forger's own partition, so the learner's checks of the orders are what refuses it.
  auto w =
      dds::open_writer<activesense_msg_EpisodeResult>(*p.value(), wire::worker_partition("forger"));
  ASSERT_TRUE(w) << w.error();
  const auto deadline = Clock::now() + std::chrono::seconds(20);
  while (w->matched_readers() == 0 && Clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  ASSERT_GT(w->matched_readers(), 0);
  // Facts only, as a worker sends an evaluation episode.
  const auto send = [&](std::uint32_t task, std::uint64_t index, std::uint64_t seed,
                        std::int64_t version) {
    EpisodeResult e;
    e.seed = seed;
    e.outcome = Outcome::kGoal;
    e.total_return = 1e6;
    wire::EpisodeMessage m;
    encode_episode({"fg", index, "forger", version, task}, e, m);
    ASSERT_TRUE(w->write(m.msg));
    ASSERT_TRUE(w->wait_for_acks(10.0));
  };
  const auto rejected = [&](int n) {
    return wait_status(f, "state", "fg", [n](const nlohmann::json& s) {
      return s["rejected_samples"].get<int>() >= n;
    });
  };
  ASSERT_TRUE(wait_status(f, "state", "fg", [](const nlohmann::json& s) {
    return s["state"] == "RUNNING";
  })) << f.log("learner.log");
  send(1, 0, episode_seed(1001, 0), 0);  // during training
  ASSERT_TRUE(rejected(1)) << f.log("learner.log");
  {
    // Two episodes: the training batch, then the learner waits in phase tuning.
    Process trainer(ACTIVESENSE_WORKER, {"--domain", f.domain, "--id", "t", "--max-episodes", "2"},
                    f.path("worker-t.log"));
    ASSERT_EQ(trainer.wait(120), 0) << f.log("worker-t.log");
  }
  ASSERT_TRUE(wait_status(f, "state", "fg", [](const nlohmann::json& s) {
    return s["phase"] == "tuning";
  })) << f.log("learner.log");
  send(7, 0, episode_seed(1001, 0), 1);  // no such task in phase tuning
  send(1, 5, episode_seed(1001, 5), 1);  // outside the task's two episodes
  send(1, 0, episode_seed(1001, 1), 1);  // another index's seed
  send(1, 0, episode_seed(1001, 0), 0);  // not the final policy version
  ASSERT_TRUE(rejected(5)) << f.log("learner.log");
  // Right in every respect but no order asked the forger for it: not stored either.
  send(1, 0, episode_seed(1001, 0), 1);
  ASSERT_TRUE(wait_status(f, "state", "fg", [](const nlohmann::json& s) {
    return s["unordered_samples"].get<int>() >= 1;
  })) << f.log("learner.log");
  EXPECT_EQ(evaluation_rows(f, "state", 1), 0);
  EXPECT_NE(f.log("learner.log")
                .find("episode 0 of evaluation task 1 from worker 'forger': no order of this "
                      "learner asked for it"),
            std::string::npos)
      << f.log("learner.log");
  auto honest = f.worker("honest");
  ASSERT_EQ(learner->wait(120), 0) << f.log("learner.log");
  const auto s = status_of(f, "state", "fg");
  EXPECT_EQ(s["state"], "SUCCEEDED");
  EXPECT_EQ(s["rejected_samples"], 5);
  EXPECT_EQ(evaluation_rows(f, "state", 1), 2 + 2 * 2);  // tuning; learned and pointing
  const auto results = read_json(f.path("state/experiments/fg/evaluation.json"));
  for (const auto& row : results["evaluation"])
    EXPECT_LT(row["summary"]["return_mean"].get<double>(), 1e5) << "no forged return counted";
  const std::string log = f.log("learner.log");
  for (const char* why : {"an episode of evaluation task 1 during training",
                          "evaluation task 7 is not one of phase tuning",
                          "episode index 5 is outside evaluation task 1",
                          "episode seed does not match its index in evaluation task 1",
                          "evaluation task 1 runs under policy version 1, not 0"})
    EXPECT_NE(log.find(why), std::string::npos) << why << " in\n" << log;
}

}  // namespace
}  // namespace activesense
