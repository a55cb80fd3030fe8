// An experiment's evaluation as work for the cluster (DESIGN13, "An experiment is the whole
// protocol"): the evaluation tasks a learner hands out in work orders (their task_json) and a
// worker runs, the plan of an experiment's tuning and evaluation phases (task numbers fixed by the
// configuration alone, so a restarted learner finds its stored episodes under the same numbers),
// and the results_json built from the episodes' facts: the tuning sweeps, the evaluation table
// and the paired differences of the learned policy against every other strategy.
//
// The facts of an episode (outcome, miss distance, return, duration) are all an evaluation needs,
// so summaries built from them leave out the transition count, which they do not carry.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "evaluation/evaluation.hpp"

namespace activesense {

// One evaluation task: `strategy` (a fileless make_policy_from_spec name, or "learned": the
// experiment's policy at the order's version, acting greedily) under `settings` (a config
// fragment apply_tuned takes), episode i seeded episode_seed(seed, i) as `activesense evaluate
// --seed` seeds its episode i. Random starts only.
struct EvaluationTask {
  std::uint32_t task = 0;  // 1..: the EpisodeResult.task of its episodes
  std::string strategy;
  nlohmann::json settings = nlohmann::json::object();
  std::uint64_t seed = 0;
};
inline constexpr std::string_view kLearnedStrategy = "learned";
inline constexpr std::size_t kMaxTaskJsonBytes = 64 * 1024;
std::string task_to_json(const EvaluationTask& t);
// Every field present and of its type, no other; protocol "random"; errors name the field.
Result<EvaluationTask> task_from_json(std::string_view text);

// A planned task and how many episodes it runs.
struct PlannedTask {
  EvaluationTask task;
  int episodes = 0;
};
// Phase tuning: for each of evaluation.baselines in order, each of its tune_candidates (tuning
// values for panning and pointing), tasks 1, 2, ... on the tuning seed.
Result<std::vector<PlannedTask>> plan_tuning(const ExperimentConfig& c);
// Phase evaluation, numbered on from the tuning tasks: the learned policy, each baseline under
// its best tuned setting (`tuned` in evaluation.baselines' order), then evaluation.also, on the
// evaluation seed.
Result<std::vector<PlannedTask>> plan_evaluation(const ExperimentConfig& c,
                                                 const std::vector<TuneResult>& tuned);

// The sweeps of phase tuning from their tasks' episodes (`episodes[k]` the episodes of
// tuning[k], in index order).
Result<std::vector<TuneResult>> tuning_results(
    const std::vector<PlannedTask>& tuning,
    const std::vector<std::vector<EpisodeResult>>& episodes);

// One evaluated strategy's episodes, in index order.
struct StrategyEpisodes {
  std::string policy;
  std::vector<EpisodeResult> episodes;
};
// results_json: {"tuning": [...], "evaluation": [{"policy", "summary"}], "paired": [...]}, the
// paired rows comparing evaluation[0] (the learned policy) with each of the others.
Result<nlohmann::json> experiment_results_json(const std::vector<TuneResult>& tuning,
                                               const std::vector<StrategyEpisodes>& evaluation);
// summary_to_json without the transition count (facts carry none).
nlohmann::json facts_summary_to_json(const Summary& s);

}  // namespace activesense
