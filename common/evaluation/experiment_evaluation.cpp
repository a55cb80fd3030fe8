// Evaluation tasks, the phases' plan and results_json; see experiment_evaluation.hpp.
#include "evaluation/experiment_evaluation.hpp"

#include <limits>

#include "evaluation/paired.hpp"

namespace activesense {

std::string task_to_json(const EvaluationTask& t) {
  return nlohmann::json{{"task", t.task},
                        {"strategy", t.strategy},
                        {"settings", t.settings},
                        {"seed", t.seed},
                        {"protocol", "random"}}
      .dump();
}

Result<EvaluationTask> task_from_json(std::string_view text) {
  using R = Result<EvaluationTask>;
  if (text.size() > kMaxTaskJsonBytes)
    return R::failure("task_json: " + std::to_string(text.size()) + " bytes, more than " +
                      std::to_string(kMaxTaskJsonBytes));
  const auto j = nlohmann::json::parse(text, nullptr, false);
  if (j.is_discarded() || !j.is_object()) return R::failure("task_json: not a JSON object");
  for (const char* key : {"task", "strategy", "settings", "seed", "protocol"})
    if (!j.contains(key)) return R::failure(std::string("task_json: no ") + key);
  if (j.size() != 5) {
    for (const auto& [key, v] : j.items())
      if (key != "task" && key != "strategy" && key != "settings" && key != "seed" &&
          key != "protocol")
        return R::failure("task_json: unknown key " + key.substr(0, 64));
  }
  EvaluationTask t;
  const auto& task = j["task"];
  if (!task.is_number_unsigned() || task.get<std::uint64_t>() < 1 ||
      task.get<std::uint64_t>() > std::numeric_limits<std::uint32_t>::max())
    return R::failure("task_json: task must be a whole number between 1 and 4294967295");
  t.task = static_cast<std::uint32_t>(task.get<std::uint64_t>());
  const auto& strategy = j["strategy"];
  if (!strategy.is_string() || (strategy.get<std::string>() != kLearnedStrategy &&
                                !is_fileless_strategy(strategy.get<std::string>())))
    return R::failure(
        "task_json: strategy must be learned, random, ball, always-ACTION, pointing, panning or "
        "greedy");
  t.strategy = strategy.get<std::string>();
  if (!j["settings"].is_object()) return R::failure("task_json: settings must be an object");
  t.settings = j["settings"];
  if (!j["seed"].is_number_unsigned())
    return R::failure("task_json: seed must be a non-negative integer");
  t.seed = j["seed"].get<std::uint64_t>();
  if (j["protocol"] != "random") return R::failure("task_json: protocol must be random");
  return t;
}

Result<std::vector<PlannedTask>> plan_tuning(const ExperimentConfig& c) {
  using R = Result<std::vector<PlannedTask>>;
  std::vector<PlannedTask> out;
  std::uint32_t next = 1;
  for (const auto& strategy : c.evaluation.baselines) {
    auto candidates = tune_candidates(
        strategy, strategy == "greedy" ? std::vector<double>{} : c.evaluation.tuning_values);
    if (!candidates) return R::failure("evaluation.baselines: " + candidates.error());
    for (auto& params : candidates.value())
      out.push_back({{next++, strategy, std::move(params), c.evaluation.tuning_seed},
                     c.evaluation.tuning_episodes});
  }
  return out;
}

Result<std::vector<PlannedTask>> plan_evaluation(const ExperimentConfig& c,
                                                 const std::vector<TuneResult>& tuned) {
  using R = Result<std::vector<PlannedTask>>;
  auto tuning = plan_tuning(c);
  if (!tuning) return tuning.error_value();
  if (tuned.size() != c.evaluation.baselines.size())
    return R::failure("evaluation: " + std::to_string(tuned.size()) + " tuned baselines, " +
                      std::to_string(c.evaluation.baselines.size()) + " planned");
  std::uint32_t next = static_cast<std::uint32_t>(tuning->size()) + 1;
  const auto task = [&](const std::string& strategy, nlohmann::json settings) {
    return PlannedTask{{next++, strategy, std::move(settings), c.evaluation.evaluation_seed},
                       c.evaluation.evaluation_episodes};
  };
  std::vector<PlannedTask> out;
  out.push_back(task(std::string(kLearnedStrategy), nlohmann::json::object()));
  for (std::size_t i = 0; i < tuned.size(); ++i) {
    const TuneResult& r = tuned[i];
    if (r.strategy != c.evaluation.baselines[i] || r.best < 0 ||
        r.best >= static_cast<int>(r.points.size()))
      return R::failure("evaluation: no best setting of " + c.evaluation.baselines[i]);
    out.push_back(task(r.strategy, r.points[r.best].params));
  }
  for (const auto& s : c.evaluation.also) out.push_back(task(s, nlohmann::json::object()));
  return out;
}

Result<std::vector<TuneResult>> tuning_results(
    const std::vector<PlannedTask>& tuning,
    const std::vector<std::vector<EpisodeResult>>& episodes) {
  using R = Result<std::vector<TuneResult>>;
  if (episodes.size() != tuning.size())
    return R::failure("tuning: " + std::to_string(episodes.size()) + " tasks' episodes for " +
                      std::to_string(tuning.size()) + " tasks");
  std::vector<TuneResult> out;
  for (std::size_t k = 0; k < tuning.size(); ++k) {
    const EvaluationTask& t = tuning[k].task;
    if (out.empty() || out.back().strategy != t.strategy) out.push_back({t.strategy, {}, -1});
    out.back().add({t.settings, summarise(episodes[k])});
  }
  return out;
}

nlohmann::json facts_summary_to_json(const Summary& s) {
  nlohmann::json j = summary_to_json(s);
  j.erase("transitions");
  return j;
}

Result<nlohmann::json> experiment_results_json(const std::vector<TuneResult>& tuning,
                                               const std::vector<StrategyEpisodes>& evaluation) {
  nlohmann::json out = {{"tuning", nlohmann::json::array()},
                        {"evaluation", nlohmann::json::array()},
                        {"paired", nlohmann::json::array()}};
  for (const auto& r : tuning)
    out["tuning"].push_back({{"strategy", r.strategy},
                             {"points", tune_points_to_json(r, facts_summary_to_json)},
                             {"best", r.best}});
  for (const auto& s : evaluation)
    out["evaluation"].push_back(
        {{"policy", s.policy}, {"summary", facts_summary_to_json(summarise(s.episodes))}});
  if (evaluation.empty()) return out;
  const auto learned = episode_records(evaluation[0].episodes);
  for (std::size_t i = 1; i < evaluation.size(); ++i) {
    const auto other = episode_records(evaluation[i].episodes);
    auto c = paired_comparison(evaluation[0].policy, learned, evaluation[i].policy, other);
    if (!c) return c.error_value();
    out["paired"].push_back(paired_comparison_to_json(c.value(), learned, other));
  }
  return out;
}

}  // namespace activesense
