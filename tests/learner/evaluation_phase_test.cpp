// The evaluation phases beside a real evaluation store (SQLite in a temporary directory): the
// plan from the configuration, what arrives checked (copies ignored, what no honest worker sends
// rejected with the reason), pending episodes open again after a failed write, tuning moving on
// to evaluation under the best setting, a phase rebuilt from the store as a restarted learner
// rebuilds it, and the store itself (facts kept to the bit, duplicates dropped, a newer schema
// refused).
#include "evaluation_phase.hpp"

#include <gtest/gtest.h>
#include <sqlite3.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>

#include "episode/batch.hpp"

namespace activesense::learner {
namespace {

namespace fs = std::filesystem;

struct Dir {
  fs::path path;
  Dir() {
    path = fs::temp_directory_path() /
           ("as-evaluation-" + std::to_string(::getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~Dir() { fs::remove_all(path); }
  std::string db() const { return (path / "evaluation.sqlite").string(); }
};

wire::ExperimentId id(const char* s) { return wire::ExperimentId::parse(s).value(); }

ExperimentConfig tiny() {
  ExperimentConfig c;
  c.evaluation.tuning_episodes = 2;
  c.evaluation.evaluation_episodes = 3;
  c.evaluation.baselines = {"pointing"};
  c.evaluation.tuning_values = {0.5, 1.5};
  c.evaluation.also = {"ball"};
  return c;
}

EvaluationEpisode episode(std::uint32_t task, std::uint64_t index, std::uint64_t task_seed,
                          double total_return) {
  EvaluationEpisode e;
  e.task = task;
  e.index = index;
  e.worker_id = "w";
  e.facts.seed = episode_seed(task_seed, index);
  e.facts.outcome = Outcome::kGoal;
  e.facts.total_return = total_return;
  e.facts.duration_s = 1.5;
  return e;
}

// Every open episode of the current phase, arrived with return `r(task, index)`.
template <class R>
void arrive_all(EvaluationPhase& p, std::uint64_t task_seed, R r) {
  for (const auto& t : p.open_tasks())
    for (std::uint64_t s = t.scan_from_slot; s < t.end_slot; ++s) {
      const std::uint64_t i = s - t.first_slot;
      std::string why;
      const std::uint32_t task = t.task->task.task;
      if (p.check(task, i, episode_seed(task_seed, i), p.policy_version(), why) ==
          EvaluationPhase::Verdict::kStore)
        p.arrived(episode(task, i, task_seed, r(task, i)));
    }
}

TEST(EvaluationStore, KeepsFactsToTheBitAndDropsCopies) {
  Dir d;
  {
    auto store = EvaluationStore::open(d.db());
    ASSERT_TRUE(store) << store.error();
    EvaluationEpisode short_miss = episode(2, 5, 9, -0.1);
    short_miss.facts.outcome = Outcome::kMiss;
    short_miss.facts.miss_distance_cm = INFINITY;  // a miss that never reached the goal line
    short_miss.facts.seed = UINT64_MAX;
    ASSERT_TRUE((*store)->add(id("e"), {short_miss, episode(2, 1, 9, 1.0 / 3.0)}));
    ASSERT_TRUE((*store)->add(id("e"), {episode(2, 1, 9, 99.0)}));  // a copy: dropped
    ASSERT_TRUE((*store)->add(id("other"), {episode(2, 1, 9, 7.0)}));
  }
  auto store = EvaluationStore::open(d.db());  // reopened: still there
  ASSERT_TRUE(store) << store.error();
  auto held = (*store)->episodes(id("e"), 2);
  ASSERT_TRUE(held) << held.error();
  ASSERT_EQ(held->size(), 2u);
  EXPECT_EQ((*held)[0].index, 1u);
  EXPECT_EQ((*held)[0].facts.total_return, 1.0 / 3.0);
  EXPECT_EQ((*held)[1].facts.outcome, Outcome::kMiss);
  EXPECT_TRUE(std::isinf((*held)[1].facts.miss_distance_cm));
  EXPECT_EQ((*held)[1].facts.seed, UINT64_MAX);
  EXPECT_EQ((*store)->indices(id("e"), 2).value(), (std::vector<std::uint64_t>{1, 5}));
  EXPECT_TRUE((*store)->indices(id("e"), 3).value().empty());
}

TEST(EvaluationStore, ANewerSchemaIsRefused) {
  Dir d;
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(d.db().c_str(), &db), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(db, "PRAGMA user_version=99;", nullptr, nullptr, nullptr), SQLITE_OK);
  sqlite3_close(db);
  auto store = EvaluationStore::open(d.db());
  ASSERT_FALSE(store);
  EXPECT_NE(store.error().find("has schema version 99, newer than this learner's 1"),
            std::string::npos)
      << store.error();
  EXPECT_FALSE(EvaluationStore::open((d.path / "no" / "such" / "dir.sqlite").string()));
}

TEST(EvaluationPhase, ChecksWhatArrives) {
  Dir d;
  auto store = EvaluationStore::open(d.db()).value();
  auto p = EvaluationPhase::start(id("e"), tiny(), 2, *store);
  ASSERT_TRUE(p) << p.error();
  EvaluationPhase& ph = *p.value();
  EXPECT_EQ(ph.phase(), wire::Phase::kTuning);
  EXPECT_EQ(ph.episodes_total(), 4u);  // two thresholds, two episodes each
  const auto seed = [](std::uint64_t i) { return episode_seed(1001, i); };
  std::string why;
  using V = EvaluationPhase::Verdict;
  EXPECT_EQ(ph.check(2, 1, seed(1), 2, why), V::kStore);
  const std::vector<
      std::tuple<std::uint32_t, std::uint64_t, std::uint64_t, std::int64_t, std::string>>
      bad = {
          {3, 0, seed(0), 2, "evaluation task 3 is not one of phase tuning"},
          {4000000000u, 0, seed(0), 2, "evaluation task 4000000000 is not one of phase tuning"},
          {1, 2, seed(2), 2, "episode index 2 is outside evaluation task 1 (2 episodes)"},
          {1, 1099511627775ULL, seed(0), 2, "outside evaluation task 1"},
          {1, 0, seed(1), 2, "episode seed does not match its index in evaluation task 1"},
          {1, 0, episode_seed(2001, 0), 2, "episode seed does not match"},
          {1, 0, seed(0), 1, "evaluation task 1 runs under policy version 2, not 1"},
          {1, 0, seed(0), -5, "runs under policy version 2, not -5"},
      };
  for (const auto& [task, index, s, version, message] : bad) {
    why.clear();
    EXPECT_EQ(ph.check(task, index, s, version, why), V::kReject) << message;
    EXPECT_NE(why.find(message), std::string::npos) << why;
  }
  // Pending: neither handed out nor stored twice; a failed write opens it again.
  const std::uint64_t slot = ph.arrived(episode(2, 1, 1001, 0.5));
  EXPECT_EQ(slot, 3u);
  EXPECT_TRUE(ph.slot_taken(3));
  EXPECT_EQ(ph.check(2, 1, seed(1), 2, why), V::kIgnore);
  EXPECT_EQ(ph.episodes_done(), 0u);
  ASSERT_TRUE(ph.flush(*store));
  EXPECT_EQ(ph.episodes_done(), 1u);
  EXPECT_EQ(ph.check(2, 1, seed(1), 2, why), V::kIgnore);
  EXPECT_FALSE(ph.advance(*store).value());  // three to go
}

// An evaluation episode counts only from the worker its order went to: another worker's order,
// an index next to it, another task's same index, and names that differ slightly are no one's.
TEST(EvaluationPhase, AResultCountsOnlyFromTheWorkerItWasOrderedFrom) {
  Dir d;
  auto store = EvaluationStore::open(d.db()).value();
  auto p = EvaluationPhase::start(id("e"), tiny(), 2, *store);
  ASSERT_TRUE(p) << p.error();
  EvaluationPhase& ph = *p.value();
  const auto tasks = ph.open_tasks();
  ASSERT_GE(tasks.size(), 2u);
  const std::uint32_t t1 = tasks[0].task->task.task, t2 = tasks[1].task->task.task;
  // w1 holds episode 1 of the first task, w2 episode 0 of the second.
  ph.ordered({"w1", 1, {tasks[0].first_slot + 1}});
  ph.ordered({"w2", 2, {tasks[1].first_slot + 0}});
  EXPECT_TRUE(ph.ordered_from(t1, 1, "w1"));
  EXPECT_TRUE(ph.ordered_from(t2, 0, "w2"));
  EXPECT_FALSE(ph.ordered_from(t1, 1, "w2"));  // w1's order, reported by w2
  EXPECT_FALSE(ph.ordered_from(t2, 0, "w1"));  // w2's order, reported by w1
  EXPECT_FALSE(ph.ordered_from(t1, 0, "w1"));  // the index beside its own
  EXPECT_FALSE(ph.ordered_from(t2, 1, "w1"));  // its index in another task
  for (const char* name : {"", "w", "w1 ", "W1", "w10", "../w1"})
    EXPECT_FALSE(ph.ordered_from(t1, 1, name)) << "'" << name << "'";
  EXPECT_FALSE(ph.ordered_from(4000000000u, 1, "w1"));  // no such task
}

TEST(EvaluationPhase, TuningMovesOnUnderTheBestSettingAndARestartResumes) {
  Dir d;
  auto store = EvaluationStore::open(d.db()).value();
  const ExperimentConfig c = tiny();
  {
    auto p = EvaluationPhase::start(id("e"), c, 2, *store).value();
    // Threshold 1.5 (task 2) scores best.
    arrive_all(*p, 1001, [](std::uint32_t task, std::uint64_t) { return task == 2 ? 4.0 : 1.0; });
    ASSERT_TRUE(p->flush(*store));
    ASSERT_TRUE(p->advance(*store).value());
    EXPECT_EQ(p->phase(), wire::Phase::kEvaluation);
    EXPECT_EQ(p->episodes_total(), 9u);  // learned, pointing, ball: three each
    const auto open = p->open_tasks();
    ASSERT_EQ(open.size(), 3u);
    EXPECT_EQ(open[0].task->task.strategy, "learned");
    EXPECT_EQ(open[1].task->task.strategy, "pointing");
    EXPECT_EQ(open[1].task->task.settings,
              nlohmann::json::parse(R"({"pointing": {"goal_bearing_entropy_threshold": 1.5}})"));
    EXPECT_EQ(open[1].task->task.seed, 2001u);
    EXPECT_EQ(open[2].first_slot, 6u);
    std::string why;
    // A late tuning copy is ignored now; an evaluation episode of the learned policy is stored.
    EXPECT_EQ(p->check(1, 0, episode_seed(1001, 0), 2, why), EvaluationPhase::Verdict::kIgnore);
    p->arrived(episode(3, 0, 2001, 2.0));
    ASSERT_TRUE(p->flush(*store));
    EXPECT_FALSE(p->results_json(*store));  // not done
  }
  // A restarted learner: the same phase, with what the store holds.
  auto again = EvaluationPhase::start(id("e"), c, 2, *store);
  ASSERT_TRUE(again) << again.error();
  EvaluationPhase& p = *again.value();
  EXPECT_EQ(p.phase(), wire::Phase::kEvaluation);
  EXPECT_EQ(p.episodes_done(), 1u);
  EXPECT_TRUE(p.slot_taken(0));
  EXPECT_FALSE(p.slot_taken(1));
  arrive_all(p, 2001, [](std::uint32_t task, std::uint64_t i) { return task * 10.0 + i; });
  ASSERT_TRUE(p.flush(*store));
  ASSERT_TRUE(p.advance(*store).value());
  EXPECT_EQ(p.phase(), wire::Phase::kDone);
  EXPECT_TRUE(p.open_tasks().empty());
  auto results = p.results_json(*store);
  ASSERT_TRUE(results) << results.error();
  const auto& r = results.value();
  EXPECT_EQ(r["tuning"][0]["best"], 1);
  EXPECT_EQ(r["evaluation"][0]["policy"], "learned");
  EXPECT_EQ(r["evaluation"][0]["summary"]["return_mean"], (2.0 + 31.0 + 32.0) / 3.0);
  EXPECT_EQ(r["evaluation"][2]["policy"], "ball");
  EXPECT_EQ(r["paired"][1]["return_difference"]["mean"],
            ((2.0 - 50.0) + (31.0 - 51.0) + (32.0 - 52.0)) / 3.0);
}

TEST(EvaluationPhase, NothingToTuneStartsWithTheEvaluation) {
  Dir d;
  auto store = EvaluationStore::open(d.db()).value();
  ExperimentConfig c = tiny();
  c.evaluation.baselines = {};
  c.evaluation.also = {};
  auto p = EvaluationPhase::start(id("e"), c, 1, *store);
  ASSERT_TRUE(p) << p.error();
  EXPECT_EQ((*p)->phase(), wire::Phase::kEvaluation);
  EXPECT_EQ((*p)->episodes_total(), 3u);
  std::string why;
  EXPECT_EQ((*p)->check(1, 0, episode_seed(2001, 0), 1, why), EvaluationPhase::Verdict::kStore);
}

}  // namespace
}  // namespace activesense::learner
