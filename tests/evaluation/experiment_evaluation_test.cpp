// Evaluation tasks (their JSON, good and bad), the phases' plan, and results_json from episode
// facts: equal to what the in-process evaluation gives on the same seeds.
#include "evaluation/experiment_evaluation.hpp"

#include <gtest/gtest.h>

namespace activesense {
namespace {

TEST(EvaluationTask, RoundTrips) {
  const EvaluationTask t{
      7, "pointing", {{"pointing", {{"goal_bearing_entropy_threshold", 0.5}}}}, UINT64_MAX};
  auto back = task_from_json(task_to_json(t));
  ASSERT_TRUE(back) << back.error();
  EXPECT_EQ(back->task, 7u);
  EXPECT_EQ(back->strategy, "pointing");
  EXPECT_EQ(back->settings, t.settings);
  EXPECT_EQ(back->seed, UINT64_MAX);
  EXPECT_TRUE(task_from_json(
      R"({"task": 1, "strategy": "learned", "settings": {}, "seed": 0, "protocol": "random"})"));
}

TEST(EvaluationTask, BadInputIsAnErrorNamingTheField) {
  const std::string ok_rest = R"("settings": {}, "seed": 3, "protocol": "random")";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"", "task_json: not a JSON object"},
      {"[1]", "task_json: not a JSON object"},
      {R"({"task": 1, "strategy": "ball", "settings": {)", "task_json: not a JSON object"},
      {R"({"strategy": "ball", )" + ok_rest + "}", "task_json: no task"},
      {R"({"task": 0, "strategy": "ball", )" + ok_rest + "}",
       "task_json: task must be a whole number between 1 and 4294967295"},
      {R"({"task": 4294967296, "strategy": "ball", )" + ok_rest + "}",
       "task_json: task must be a whole number between 1 and 4294967295"},
      {R"({"task": -1, "strategy": "ball", )" + ok_rest + "}", "task must be a whole number"},
      {R"({"task": 1.5, "strategy": "ball", )" + ok_rest + "}", "task must be a whole number"},
      {R"({"task": "1", "strategy": "ball", )" + ok_rest + "}", "task must be a whole number"},
      {R"({"task": 1, "strategy": "../../etc/policy.json", )" + ok_rest + "}",
       "task_json: strategy must be learned, random, ball"},
      {R"({"task": 1, "strategy": "ball-near:pointing", )" + ok_rest + "}",
       "strategy must be learned"},
      {R"({"task": 1, "strategy": 3, )" + ok_rest + "}", "strategy must be learned"},
      {R"({"task": 1, "strategy": "ball", "settings": [], "seed": 3, "protocol": "random"})",
       "task_json: settings must be an object"},
      {R"({"task": 1, "strategy": "ball", "settings": {}, "seed": -3, "protocol": "random"})",
       "task_json: seed must be a non-negative integer"},
      {R"({"task": 1, "strategy": "ball", "settings": {}, "seed": 1e400, "protocol": "random"})",
       "task_json: not a JSON object"},
      {R"({"task": 1, "strategy": "ball", "settings": {}, "seed": 3, "protocol": "robot"})",
       "task_json: protocol must be random"},
      {R"({"task": 1, "strategy": "ball", )" + ok_rest + R"(, "extra": 1})",
       "task_json: unknown key extra"},
      {std::string(kMaxTaskJsonBytes + 1, ' '), "task_json: 65537 bytes, more than 65536"},
  };
  for (const auto& [text, message] : cases) {
    const auto r = task_from_json(text);
    ASSERT_FALSE(r) << text.substr(0, 200);
    EXPECT_NE(r.error().find(message), std::string::npos)
        << text.substr(0, 200) << ": " << r.error();
  }
}

TEST(EvaluationPlan, TheDefaultsAreScriptsRunsSweepsAndTable) {
  const ExperimentConfig c;
  auto tuning = plan_tuning(c);
  ASSERT_TRUE(tuning) << tuning.error();
  ASSERT_EQ(tuning->size(), 13u + 13u + 30u);
  for (std::size_t k = 0; k < tuning->size(); ++k) {
    EXPECT_EQ((*tuning)[k].task.task, k + 1);
    EXPECT_EQ((*tuning)[k].task.seed, 1001u);
    EXPECT_EQ((*tuning)[k].episodes, 300);
  }
  EXPECT_EQ((*tuning)[0].task.strategy, "pointing");
  EXPECT_EQ((*tuning)[13].task.strategy, "panning");
  EXPECT_EQ((*tuning)[26].task.strategy, "greedy");
  std::vector<TuneResult> tuned;
  for (const char* s : {"pointing", "panning", "greedy"})
    tuned.push_back({s, {{{{s, {{"x", 1}}}}, {}}, {{{s, {{"x", 2}}}}, {}}}, 1});
  auto evaluation = plan_evaluation(c, tuned);
  ASSERT_TRUE(evaluation) << evaluation.error();
  ASSERT_EQ(evaluation->size(), 5u);
  const std::vector<std::string> names = {"learned", "pointing", "panning", "greedy", "ball"};
  for (std::size_t i = 0; i < names.size(); ++i) {
    const PlannedTask& p = (*evaluation)[i];
    EXPECT_EQ(p.task.strategy, names[i]);
    EXPECT_EQ(p.task.task, 57 + i);
    EXPECT_EQ(p.task.seed, 2001u);
    EXPECT_EQ(p.episodes, 1000);
  }
  EXPECT_EQ((*evaluation)[2].task.settings, tuned[1].points[1].params);
  EXPECT_EQ((*evaluation)[0].task.settings, nlohmann::json::object());
  // The tuned results must match the plan.
  tuned.pop_back();
  EXPECT_FALSE(plan_evaluation(c, tuned));
}

TEST(EvaluationPlan, TuningValuesLimitTheThresholdSweepsOnly) {
  ExperimentConfig c;
  c.evaluation.tuning_values = {0.5, 1.0};
  auto tuning = plan_tuning(c);
  ASSERT_TRUE(tuning);
  EXPECT_EQ(tuning->size(), 2u + 2u + 30u);
  EXPECT_EQ((*tuning)[1].task.settings,
            nlohmann::json::parse(R"({"pointing": {"goal_bearing_entropy_threshold": 1.0}})"));
  c.evaluation.baselines = {};
  auto none = plan_tuning(c);
  ASSERT_TRUE(none);
  EXPECT_TRUE(none->empty());
  auto evaluation = plan_evaluation(c, {});
  ASSERT_TRUE(evaluation);
  ASSERT_EQ(evaluation->size(), 2u);  // learned and ball
  EXPECT_EQ((*evaluation)[0].task.task, 1u);
}

EpisodeResult facts(Outcome o, double ret) {
  EpisodeResult e;
  e.outcome = o;
  e.total_return = ret;
  return e;
}

TEST(ResultsJson, TuningBestPairedRowsByHand) {
  TuneResult sweep{"pointing", {}, -1};
  sweep.add({{{"pointing", {{"goal_bearing_entropy_threshold", 0.5}}}},
             summarise({facts(Outcome::kGoal, 1.0)})});
  sweep.add({{{"pointing", {{"goal_bearing_entropy_threshold", 1.0}}}},
             summarise({facts(Outcome::kGoal, 3.0)})});
  sweep.add({{{"pointing", {{"goal_bearing_entropy_threshold", 1.5}}}},
             summarise({facts(Outcome::kGoal, 3.0)})});  // equal: the first stays best
  EXPECT_EQ(sweep.best, 1);
  const std::vector<StrategyEpisodes> table = {
      {"learned",
       {facts(Outcome::kGoal, 1), facts(Outcome::kGoal, 2), facts(Outcome::kMiss, 3),
        facts(Outcome::kGoal, 4)}},
      {"pointing",
       {facts(Outcome::kGoal, 0), facts(Outcome::kLostBall, 0), facts(Outcome::kGoal, 1),
        facts(Outcome::kTimeLimit, 1)}}};
  auto j = experiment_results_json({sweep}, table);
  ASSERT_TRUE(j) << j.error();
  EXPECT_EQ((*j)["tuning"][0]["strategy"], "pointing");
  EXPECT_EQ((*j)["tuning"][0]["best"], 1);
  EXPECT_EQ((*j)["tuning"][0]["points"].size(), 3u);
  EXPECT_EQ((*j)["tuning"][0]["points"][1]["summary"]["return_mean"], 3.0);
  EXPECT_FALSE((*j)["tuning"][0]["points"][1]["summary"].contains("transitions"));
  ASSERT_EQ((*j)["evaluation"].size(), 2u);
  EXPECT_EQ((*j)["evaluation"][0]["policy"], "learned");
  EXPECT_EQ((*j)["evaluation"][0]["summary"]["goals"], 3);
  EXPECT_EQ((*j)["evaluation"][1]["summary"]["return_mean"], 0.5);
  ASSERT_EQ((*j)["paired"].size(), 1u);
  const auto& p = (*j)["paired"][0];
  EXPECT_EQ(p["a"], "learned");
  EXPECT_EQ(p["b"], "pointing");
  EXPECT_EQ(p["episodes"], 4);
  EXPECT_EQ(p["return_difference"]["mean"], 2.0);  // differences 1, 2, 2, 3
  const double half = 3.182446305 * std::sqrt(2.0 / 3.0) / 2.0;
  EXPECT_NEAR(p["return_difference"]["ci95"][0].get<double>(), 2.0 - half, 1e-8);
  EXPECT_NEAR(p["return_difference"]["ci95"][1].get<double>(), 2.0 + half, 1e-8);
  EXPECT_EQ(p["goals"]["a_only"], 2);  // episodes 1 and 3
  EXPECT_EQ(p["goals"]["b_only"], 1);  // episode 2
  EXPECT_DOUBLE_EQ(p["goals"]["mcnemar_p"].get<double>(), 1.0);
  EXPECT_EQ(p["lost_balls"]["a_only"], 0);
  EXPECT_EQ(p["lost_balls"]["b_only"], 1);  // episode 1
  EXPECT_DOUBLE_EQ(p["lost_balls"]["mcnemar_p"].get<double>(), 1.0);
  ASSERT_TRUE(p["return_difference"]["p"].is_number());
  // The same rows as paired_comparison gives for the two runs' records (one code, not two).
  auto direct = paired_comparison("learned", episode_records(table[0].episodes), "pointing",
                                  episode_records(table[1].episodes));
  ASSERT_TRUE(direct);
  EXPECT_EQ(p, paired_comparison_to_json(direct.value(), episode_records(table[0].episodes),
                                         episode_records(table[1].episodes)));
  // Strategies run on different numbers of episodes cannot be paired.
  auto bad = experiment_results_json({}, {table[0], {"ball", {facts(Outcome::kGoal, 1)}}});
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error(),
            "learned against ball: not the same episodes (4 against 1), refused for pairing");
  // Nor can episodes on other seeds (a task run on another evaluation seed).
  auto moved = table;
  for (auto& e : moved[1].episodes) e.seed = 7;
  auto other = experiment_results_json({}, moved);
  ASSERT_FALSE(other);
  EXPECT_NE(other.error().find("learned against pointing: episode 0 is not the same episode"),
            std::string::npos)
      << other.error();
}

TEST(ResultsJson, FactsGiveTheInProcessSummaryExceptTransitions) {
  // What a worker publishes (the facts) summarises as `activesense evaluate` does in process.
  ExperimentConfig c;
  c.episode.episode.time_limit_s = 5.0;
  auto policy = make_policy_from_spec("pointing", c);
  ASSERT_TRUE(policy);
  auto in_process =
      evaluate(c.episode, *policy.value(), "pointing", Protocol::kRandomStarts, 2001, 3, 1);
  ASSERT_TRUE(in_process);
  std::vector<EpisodeResult> episodes;
  for (int i = 0; i < 3; ++i) {
    auto own = policy.value()->clone();
    auto e = run_episode(c.episode, *own, episode_seed(2001, i));
    ASSERT_TRUE(e);
    EpisodeResult f;
    f.seed = e->seed;
    f.outcome = e->outcome;
    f.miss_distance_cm = e->miss_distance_cm;
    f.total_return = e->total_return;
    f.duration_s = e->duration_s;
    episodes.push_back(f);
  }
  auto j = experiment_results_json({}, {{"pointing", episodes}});
  ASSERT_TRUE(j);
  nlohmann::json expected = summary_to_json(in_process->summary);
  expected.erase("transitions");
  EXPECT_EQ((*j)["evaluation"][0]["summary"], expected);
}

}  // namespace
}  // namespace activesense
