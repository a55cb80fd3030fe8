// One experiment's phases after training (DESIGN13: an experiment is the whole protocol): phase
// tuning (every candidate of every baseline on the tuning seed), then phase evaluation (the
// learned policy, the tuned baselines and the untuned `also` strategies on the evaluation seed),
// as evaluation tasks (common/evaluation/experiment_evaluation) handed to the workers under the
// learner's leases. The plan follows from the configuration alone and the accounting from the
// evaluation store: a restarted learner rebuilds this from the store and goes on where it was.
//
// Within a phase its episodes are numbered as slots (task after task, each task's episodes in
// index order), so one lease map and the training's lease scheduler serve every task at once.
// An arrived episode is pending (neither handed out again nor counted) until flush() has written
// it; a failed write makes it open again.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "evaluation/experiment_evaluation.hpp"
#include "evaluation_store.hpp"
#include "lease_scheduler.hpp"
#include "wire/experiment_state.hpp"

namespace activesense::learner {

class EvaluationPhase {
 public:
  // After the last training batch: `policy_version` is the final one (the "learned" policy and
  // the version every order names).
  static Result<std::unique_ptr<EvaluationPhase>> start(const wire::ExperimentId& id,
                                                        const ExperimentConfig& config,
                                                        std::int64_t policy_version,
                                                        EvaluationStore& store);

  // kTuning, kEvaluation, or kDone once every evaluation episode is stored.
  wire::Phase phase() const { return phase_; }
  std::uint64_t episodes_done() const { return done_; }  // stored, of the current phase
  std::uint64_t episodes_total() const { return total_; }
  std::int64_t policy_version() const { return policy_version_; }

  enum class Verdict { kStore, kIgnore, kReject };
  // Whether an arrived evaluation episode belongs in the store: kIgnore for copies of stored or
  // pending ones and for tasks of a phase passed; kReject (why says it) for what no honest
  // worker sends.
  Verdict check(std::uint32_t task, std::uint64_t index, std::uint64_t seed,
                std::int64_t policy_version, std::string& why) const;
  // An evaluation order of the current phase went out (indices are slots): its worker may report
  // those episodes. Kept for the phase, also after the lease ends, so a slow worker delivers.
  void ordered(const LeaseScheduler::Order& o);
  // Whether an order of this phase asked `worker` for episode `index` of `task` (isolation, as
  // ExperimentRun::check asks of training episodes).
  bool ordered_from(std::uint32_t task, std::uint64_t index, std::string_view worker) const;
  // An episode check() said to store: pending until flush(). Returns its slot (for its lease).
  std::uint64_t arrived(EvaluationEpisode e);
  bool has_pending() const { return !pending_.empty(); }
  // Writes the pending episodes in one transaction. On failure they are open again (and the
  // error is the store's).
  Status flush(EvaluationStore& store);
  // When the current phase is complete: tuning moves on to evaluation (its sweeps read from the
  // store), evaluation to done. True when the phase changed; then `leases` still holds the old
  // phase's slots, for the caller to release.
  Result<bool> advance(EvaluationStore& store);
  // The results (DESIGN13's results_json), once done.
  Result<nlohmann::json> results_json(EvaluationStore& store) const;

  // A task of the current phase with open episodes: its slots are [first_slot, end_slot), its
  // episode i is slot first_slot + i.
  struct OpenTask {
    const PlannedTask* task;
    std::uint64_t first_slot, scan_from_slot, end_slot;
  };
  std::vector<OpenTask> open_tasks();
  // Stored or pending.
  bool slot_taken(std::uint64_t slot) const;

  LeaseScheduler::Leases leases;  // slot of the current phase -> lease

 private:
  EvaluationPhase(wire::ExperimentId id, ExperimentConfig config, std::int64_t version)
      : id_(std::move(id)), config_(std::move(config)), policy_version_(version) {}
  // Makes `tasks` the current phase's, with what the store holds of them.
  Status enter(wire::Phase phase, std::vector<PlannedTask> tasks, EvaluationStore& store);
  // The task of the current phase numbered `task`, or null.
  std::size_t task_position(std::uint32_t task) const;

  wire::ExperimentId id_;
  ExperimentConfig config_;
  std::int64_t policy_version_;
  wire::Phase phase_ = wire::Phase::kTuning;
  std::vector<PlannedTask> tuning_plan_;
  std::vector<TuneResult> tuned_;   // once tuning is complete
  std::vector<PlannedTask> tasks_;  // of the current phase
  std::vector<std::uint64_t> first_slot_;
  std::vector<std::vector<bool>> taken_;  // per task: stored or pending, by index
  std::vector<std::uint64_t> stored_count_;
  std::vector<std::uint64_t> taken_below_;  // per task: every index below is taken
  std::vector<EvaluationEpisode> pending_;
  std::multimap<std::uint64_t, std::string> ordered_;  // slot -> worker, this phase's orders
  std::uint64_t done_ = 0, total_ = 0;
};

}  // namespace activesense::learner
