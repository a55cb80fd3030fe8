// One experiment's run inside the learner: its configuration and trainer, the accounting of its
// current batch (which indices are stored, under which policy versions, how fast they arrived),
// its leases, and the protocol step at a complete batch. No DDS and no store writes of its own:
// the learner stores, publishes and retries; this says what to store and what was learned.
//
// Memory follows the store: the batch accounting is only ever what the store holds plus the
// episodes of the open transaction. When a transaction is rolled back, reload_batch() reads the
// accounting back from the store, so the lost episodes are simply open again (and re-issued).
#pragma once

#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "evaluation_phase.hpp"
#include "lease_scheduler.hpp"
#include "store.hpp"
#include "training/trainer.hpp"
#include "wire/messages.hpp"

namespace activesense::learner {

// What a complete batch taught: the report as stored and published, and a line for the log.
struct BatchOutcome {
  BatchReport report;
  nlohmann::json report_json;
  std::string log_line;
};

class ExperimentRun {
 public:
  using TimePoint = std::chrono::steady_clock::time_point;

  // A run of a stored experiment: its configuration and warm start parsed and applied. An error
  // names the field (the learner ends the experiment FAILED with it).
  static Result<std::unique_ptr<ExperimentRun>> start(const StoredExperiment& stored,
                                                      int solver_threads);

  // After a restart: replays every complete stored batch (LSPI is deterministic, so this lands
  // on the weights the interrupted run had), then loads the accounting of the partial one.
  Status replay(Store& store);
  // Forgets the current batch's accounting and reads it back from the store.
  Status reload_batch(Store& store);

  enum class Verdict { kStore, kIgnore, kReject, kUnordered };
  // Whether an arrived episode belongs in the store: kIgnore for late copies of what was learned
  // from already (or after the end); kReject with the reason in `why` for what no honest worker
  // sends (outside the batch, a policy version that does not exist, wrong seed); kUnordered (also
  // with `why`) for an index this learner never ordered from that worker under that policy
  // version, which an honest worker sends after a learner restart (its order was the previous
  // process's), counted apart from the rejected; neither is stored. The message itself was
  // checked by wire::decode_episode, its sender by the learner.
  Verdict check(const wire::EpisodeFacts& m, std::string& why) const;
  // An order of the current batch went out (under the current policy version): its worker may
  // report its indices. Kept until the batch completes, also after the lease ends, so a worker
  // that was merely slow still delivers.
  void ordered(const LeaseScheduler::Order& o);
  // The episode was added to the store's open transaction.
  void counted(const wire::EpisodeFacts& m, TimePoint now) {
    mark_stored(m.episode_index);
    ++versions_in_batch_[m.policy_version];
    if (live_arrivals_++ == 0) first_arrival_ = now;
    last_arrival_ = now;
    uncommitted = true;
  }
  bool batch_complete() const {
    return static_cast<int>(stored_count_) >= trainer_->episodes_per_batch();
  }
  // Learns from the complete batch as the store holds it and starts the next. Nothing when the
  // store holds less than the accounting said (the accounting is reloaded). An error of kind
  // kUnavailable is the store's (retry); any other is the training's (the experiment fails).
  Result<std::optional<BatchOutcome>> complete_batch(Store& store);

  // The open indices [from, end) of the current batch worth a scan (all below `from` stored).
  std::uint64_t scan_from();
  std::uint64_t batch_end() const;
  bool is_stored(std::uint64_t index) const {
    const std::uint64_t bit = index - stored_first_;  // wraps for an index below the batch
    return index >= stored_first_ && bit < stored_span_ &&
           (stored_bits_[bit / 64] >> (bit % 64) & 1) != 0;
  }

  const ExperimentConfig& config() const { return config_; }
  const Trainer& trainer() const { return *trainer_; }
  std::uint64_t episodes_stored() const { return trainer_->samples().episodes() + stored_count_; }
  std::size_t stored_in_batch() const { return stored_count_; }
  bool running() const { return stored.state == wire::ExperimentState::kRunning; }

  StoredExperiment stored;  // id, configuration, state, error, rejected count as stored
  LeaseScheduler::Leases leases;
  // Store failures in a row that touched this run, and until when its orders wait (back-off).
  int store_failures = 0;
  TimePoint orders_wait_until{};
  bool uncommitted = false;  // the open transaction holds episodes of this run
  bool reload_due = false;   // a transaction was lost and reload_batch() has not succeeded yet
  // The report of the last batch replay() learned: stored by the learner if the store lacks it
  // (a learner killed between learning a batch and storing its report).
  std::optional<nlohmann::json> replayed_report;
  std::size_t reported_in_batch = 0;  // what the last progress status said (or of the phase)
  // After the last batch: the tuning and evaluation phases (none with evaluation.enabled false).
  std::unique_ptr<EvaluationPhase> evaluation;
  std::uint64_t reported_rejected = 0;  // what it said of the refused (rejected and unordered)
  // Samples no order of this learner asked their (authenticated or consistent) sender for
  // (Verdict::kUnordered), since this learner's start: not stored with the rejected count.
  std::uint64_t unordered = 0;
  bool require_orders = true;  // check() asks for an order (learner::Options::require_orders)

 private:
  explicit ExperimentRun(StoredExperiment s) : stored(std::move(s)) {}
  ExperimentConfig config_;
  std::unique_ptr<Trainer> trainer_;
  // The indices of the current batch stored: one bit each from stored_first_ (the batch's first
  // index when it was last cleared). A std::set cost the ingest a node allocation and a walk down
  // ~18 levels of a 200,000-node tree per episode; the bits are episodes_per_batch / 8 bytes,
  // far below the batch's samples that the configuration's memory budget bounds.
  std::vector<std::uint64_t> stored_bits_;
  std::uint64_t stored_first_ = 0;
  std::uint64_t stored_span_ = 0;  // episodes_per_batch
  std::size_t stored_count_ = 0;
  void clear_stored();  // an empty current batch
  void mark_stored(std::uint64_t index);
  // Every index of the current batch below this one is stored: hand-out scans start here, so a
  // wake-up costs the indices in flight, not the batch size.
  std::uint64_t stored_below_ = 0;
  std::map<std::int64_t, int> versions_in_batch_;
  // Who was ordered each index of the current batch, under which policy version: the isolation
  // of experiments and workers (a sample names its experiment, index, worker and version, and
  // only an order of this run makes them true together). Orders of a learner process before a
  // restart are not here: their late episodes are refused, and the indices ordered again.
  struct OrderedTo {
    std::string worker;
    std::int64_t policy_version = 0;
  };
  std::multimap<std::uint64_t, OrderedTo> ordered_in_batch_;
  std::uint64_t live_arrivals_ = 0;  // episodes of this batch that arrived since the start
  TimePoint first_arrival_, last_arrival_;
};

}  // namespace activesense::learner
