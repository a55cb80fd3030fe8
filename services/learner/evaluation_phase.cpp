// One experiment's tuning and evaluation phases; see evaluation_phase.hpp.
#include "evaluation_phase.hpp"

#include <algorithm>

#include "episode/batch.hpp"

namespace activesense::learner {

Result<std::unique_ptr<EvaluationPhase>> EvaluationPhase::start(const wire::ExperimentId& id,
                                                                const ExperimentConfig& config,
                                                                std::int64_t policy_version,
                                                                EvaluationStore& store) {
  using R = Result<std::unique_ptr<EvaluationPhase>>;
  std::unique_ptr<EvaluationPhase> p(new EvaluationPhase(id, config, policy_version));
  auto tuning = plan_tuning(config);
  if (!tuning) return R::failure(tuning.error(), ErrorKind::kInvalidArgument);
  p->tuning_plan_ = tuning.value();
  if (Status s = p->enter(wire::Phase::kTuning, std::move(tuning.value()), store); !s)
    return s.error_value();
  // A restarted learner may find whole phases stored.
  for (;;) {
    auto moved = p->advance(store);
    if (!moved) return moved.error_value();
    if (!moved.value()) break;
  }
  return R(std::move(p));
}

Status EvaluationPhase::enter(wire::Phase phase, std::vector<PlannedTask> tasks,
                              EvaluationStore& store) {
  phase_ = phase;
  tasks_ = std::move(tasks);
  first_slot_.assign(tasks_.size(), 0);
  taken_.assign(tasks_.size(), {});
  stored_count_.assign(tasks_.size(), 0);
  taken_below_.assign(tasks_.size(), 0);
  pending_.clear();
  ordered_.clear();
  done_ = total_ = 0;
  for (std::size_t k = 0; k < tasks_.size(); ++k) {
    const auto n = static_cast<std::uint64_t>(tasks_[k].episodes);
    first_slot_[k] = total_;
    total_ += n;
    taken_[k].assign(n, false);
    auto held = store.indices(id_, tasks_[k].task.task);
    if (!held) return held.error_value();
    for (std::uint64_t i : held.value())
      if (i < n && !taken_[k][i]) {
        taken_[k][i] = true;
        ++stored_count_[k];
        ++done_;
      }
  }
  return ok_status();
}

std::size_t EvaluationPhase::task_position(std::uint32_t task) const {
  if (tasks_.empty() || task < tasks_.front().task.task) return tasks_.size();
  const std::size_t k = task - tasks_.front().task.task;
  return k < tasks_.size() ? k : tasks_.size();
}

EvaluationPhase::Verdict EvaluationPhase::check(std::uint32_t task, std::uint64_t index,
                                                std::uint64_t seed, std::int64_t policy_version,
                                                std::string& why) const {
  if (phase_ == wire::Phase::kDone) return Verdict::kIgnore;
  const std::size_t k = task_position(task);
  if (k == tasks_.size()) {
    // Tuning tasks after tuning: late copies.
    if (phase_ == wire::Phase::kEvaluation && task >= 1 && task <= tuning_plan_.size())
      return Verdict::kIgnore;
    why = "evaluation task " + std::to_string(task) + " is not one of phase " +
          std::string(wire::phase_name(phase_));
    return Verdict::kReject;
  }
  const PlannedTask& t = tasks_[k];
  if (index >= static_cast<std::uint64_t>(t.episodes)) {
    why = "episode index " + std::to_string(index) + " is outside evaluation task " +
          std::to_string(task) + " (" + std::to_string(t.episodes) + " episodes)";
    return Verdict::kReject;
  }
  if (policy_version != policy_version_) {
    why = "evaluation task " + std::to_string(task) + " runs under policy version " +
          std::to_string(policy_version_) + ", not " + std::to_string(policy_version);
    return Verdict::kReject;
  }
  if (seed != episode_seed(t.task.seed, index)) {
    why = "episode seed does not match its index in evaluation task " + std::to_string(task);
    return Verdict::kReject;
  }
  return taken_[k][index] ? Verdict::kIgnore : Verdict::kStore;
}

void EvaluationPhase::ordered(const LeaseScheduler::Order& o) {
  for (const auto slot : o.indices) ordered_.emplace(slot, o.worker);
}

bool EvaluationPhase::ordered_from(std::uint32_t task, std::uint64_t index,
                                   std::string_view worker) const {
  const std::size_t k = task_position(task);
  if (k == tasks_.size()) return false;
  const auto [from, to] = ordered_.equal_range(first_slot_[k] + index);
  for (auto it = from; it != to; ++it)
    if (it->second == worker) return true;
  return false;
}

std::uint64_t EvaluationPhase::arrived(EvaluationEpisode e) {
  const std::size_t k = task_position(e.task);
  taken_[k][e.index] = true;
  const std::uint64_t slot = first_slot_[k] + e.index;
  pending_.push_back(std::move(e));
  return slot;
}

Status EvaluationPhase::flush(EvaluationStore& store) {
  if (pending_.empty()) return ok_status();
  Status s = store.add(id_, pending_);
  for (const auto& e : pending_) {
    const std::size_t k = task_position(e.task);
    if (s) {
      ++stored_count_[k];
      ++done_;
    } else {
      taken_[k][e.index] = false;  // open again: handed out anew
      taken_below_[k] = std::min(taken_below_[k], e.index);
    }
  }
  pending_.clear();
  return s;
}

Result<bool> EvaluationPhase::advance(EvaluationStore& store) {
  if (phase_ == wire::Phase::kDone || done_ < total_ || !pending_.empty()) return false;
  if (phase_ == wire::Phase::kEvaluation) {
    phase_ = wire::Phase::kDone;
    return true;
  }
  std::vector<std::vector<EpisodeResult>> episodes;
  for (const auto& t : tasks_) {
    auto held = store.episodes(id_, t.task.task);
    if (!held) return held.error_value();
    episodes.emplace_back();
    for (auto& e : held.value()) episodes.back().push_back(std::move(e.facts));
  }
  auto tuned = tuning_results(tasks_, episodes);
  if (!tuned) return tuned.error_value();
  tuned_ = std::move(tuned.value());
  auto evaluation = plan_evaluation(config_, tuned_);
  if (!evaluation) return evaluation.error_value();
  if (Status s = enter(wire::Phase::kEvaluation, std::move(evaluation.value()), store); !s)
    return s.error_value();
  return true;
}

Result<nlohmann::json> EvaluationPhase::results_json(EvaluationStore& store) const {
  if (phase_ != wire::Phase::kDone)
    return Result<nlohmann::json>::failure("the evaluation is not complete", ErrorKind::kInternal);
  std::vector<StrategyEpisodes> table;
  for (const auto& t : tasks_) {
    auto held = store.episodes(id_, t.task.task);
    if (!held) return held.error_value();
    table.push_back({t.task.strategy, {}});
    for (auto& e : held.value()) table.back().episodes.push_back(std::move(e.facts));
  }
  return experiment_results_json(tuned_, table);
}

std::vector<EvaluationPhase::OpenTask> EvaluationPhase::open_tasks() {
  std::vector<OpenTask> out;
  if (phase_ == wire::Phase::kDone) return out;
  for (std::size_t k = 0; k < tasks_.size(); ++k) {
    const auto n = static_cast<std::uint64_t>(tasks_[k].episodes);
    auto& below = taken_below_[k];
    while (below < n && taken_[k][below]) ++below;
    if (below < n)
      out.push_back({&tasks_[k], first_slot_[k], first_slot_[k] + below, first_slot_[k] + n});
  }
  return out;
}

bool EvaluationPhase::slot_taken(std::uint64_t slot) const {
  // The task holding the slot: the last whose first slot is at or below it.
  const auto it = std::upper_bound(first_slot_.begin(), first_slot_.end(), slot);
  if (it == first_slot_.begin()) return true;
  const std::size_t k = static_cast<std::size_t>(it - first_slot_.begin()) - 1;
  const std::uint64_t i = slot - first_slot_[k];
  return i >= taken_[k].size() || taken_[k][i];
}

}  // namespace activesense::learner
