// One experiment's run; see experiment_run.hpp.
#include "experiment_run.hpp"

#include <iomanip>
#include <sstream>

#include "episode/batch.hpp"

namespace activesense::learner {

Result<std::unique_ptr<ExperimentRun>> ExperimentRun::start(const StoredExperiment& stored,
                                                            int solver_threads) {
  using R = Result<std::unique_ptr<ExperimentRun>>;
  std::unique_ptr<ExperimentRun> r(new ExperimentRun(stored));
  // No input escapes as an exception: a JSON type error is an error naming what was read.
  try {
    const auto j = nlohmann::json::parse(stored.config_json, nullptr, false);
    if (j.is_discarded() || !j.is_object()) return R::failure("configuration: not a JSON object");
    auto config = config_from_json(j);
    if (!config) return config.error_value("configuration: ");
    r->config_ = config.value();
    r->trainer_ = std::make_unique<Trainer>(r->config_, solver_threads);
    if (!stored.warm_start_json.empty()) {
      const auto w = nlohmann::json::parse(stored.warm_start_json, nullptr, false);
      if (w.is_discarded()) return R::failure("warm start: not valid JSON");
      auto ws = warm_start_from_json(w);
      if (ws) ws = embed_warm_start(ws.value(), r->trainer_->basis());
      if (!ws) return ws.error_value("warm start: ");
      if (Status s = r->trainer_->set_warm_start(ws.value()); !s)
        return s.error_value("warm start: ");
    }
  } catch (const nlohmann::json::exception& e) {
    return R::failure(std::string("configuration: ") + e.what());
  }
  return R(std::move(r));
}

Status ExperimentRun::replay(Store& store) {
  while (!trainer_->finished()) {
    const auto first = trainer_->first_episode_of(trainer_->next_batch());
    const auto n = static_cast<std::uint64_t>(trainer_->episodes_per_batch());
    auto eps = store.episodes(stored.id, first, n);
    if (!eps) return eps.error_value();
    if (eps->size() < n) break;
    std::vector<EpisodeResult> batch;
    for (auto& e : eps.value()) batch.push_back(std::move(e.episode));
    auto rep = trainer_->complete_batch(batch);
    if (!rep) return rep.error_value("replaying the stored batches: ");
    replayed_report = batch_report_to_json(rep.value());
  }
  return reload_batch(store);
}

Status ExperimentRun::reload_batch(Store& store) {
  const auto first = trainer_->first_episode_of(trainer_->next_batch());
  auto held = store.stored_indices(stored.id, first,
                                   static_cast<std::uint64_t>(trainer_->episodes_per_batch()));
  if (!held) return held.error_value();
  clear_stored();
  versions_in_batch_.clear();
  stored_below_ = first;
  for (const auto& e : held.value()) {
    mark_stored(e.index);
    ++versions_in_batch_[e.policy_version];
  }
  uncommitted = false;
  return ok_status();
}

ExperimentRun::Verdict ExperimentRun::check(const wire::EpisodeFacts& m, std::string& why) const {
  if (!running()) return Verdict::kIgnore;  // late arrivals after the end change nothing
  const Trainer& t = *trainer_;
  const std::uint64_t first = t.first_episode_of(t.next_batch());
  if (m.episode_index < first) return Verdict::kIgnore;  // a copy of one already learned from
  if (m.episode_index >= batch_end()) {
    why = "episode index " + std::to_string(m.episode_index) + " is outside the current batch";
    return Verdict::kReject;
  }
  if (m.policy_version > t.policy_version() || m.policy_version < 0) {
    why = "policy version " + std::to_string(m.policy_version) + " does not exist";
    return Verdict::kReject;
  }
  if (m.seed != episode_seed(config_.seed, m.episode_index)) {
    why = "episode seed does not match its index";
    return Verdict::kReject;
  }
  // Whatever experiment, index and version a worker claims, an order of this run must have asked
  // that worker for that index under that version.
  if (!require_orders) return Verdict::kStore;
  const auto [from, to] = ordered_in_batch_.equal_range(m.episode_index);
  bool other_worker = false, other_version = false;
  for (auto it = from; it != to; ++it) {
    if (it->second.worker != m.worker_id) {
      other_worker = true;
    } else if (it->second.policy_version != m.policy_version) {
      other_version = true;
    } else {
      return Verdict::kStore;
    }
  }
  why = "episode index " + std::to_string(m.episode_index) + " from worker '" +
        std::string(m.worker_id) + "' under policy version " + std::to_string(m.policy_version) +
        (other_version  ? ": that worker's order named another policy version"
         : other_worker ? ": the index was ordered from another worker"
                        : ": no order of this learner asked for it");
  return Verdict::kUnordered;
}

void ExperimentRun::ordered(const LeaseScheduler::Order& o) {
  for (const auto i : o.indices)
    ordered_in_batch_.emplace(i, OrderedTo{o.worker, trainer_->policy_version()});
}

std::uint64_t ExperimentRun::batch_end() const {
  return trainer_->first_episode_of(trainer_->next_batch()) +
         static_cast<std::uint64_t>(trainer_->episodes_per_batch());
}

void ExperimentRun::clear_stored() {
  stored_first_ = trainer_->first_episode_of(trainer_->next_batch());
  stored_span_ = static_cast<std::uint64_t>(trainer_->episodes_per_batch());
  stored_bits_.assign((stored_span_ + 63) / 64, 0);
  stored_count_ = 0;
}

void ExperimentRun::mark_stored(std::uint64_t index) {
  // The accounting follows the trainer: a batch begun since the last clear starts empty.
  if (stored_bits_.empty() || stored_first_ != trainer_->first_episode_of(trainer_->next_batch()))
    clear_stored();
  const std::uint64_t bit = index - stored_first_;
  // Only indices of the current batch are counted (check() stores no other).
  if (index < stored_first_ || bit >= stored_span_) return;
  std::uint64_t& word = stored_bits_[bit / 64];
  const std::uint64_t mask = std::uint64_t{1} << (bit % 64);
  if ((word & mask) == 0) ++stored_count_;
  word |= mask;
}

std::uint64_t ExperimentRun::scan_from() {
  stored_below_ = std::max(stored_below_, trainer_->first_episode_of(trainer_->next_batch()));
  const std::uint64_t end = batch_end();
  while (stored_below_ < end && is_stored(stored_below_)) ++stored_below_;
  return stored_below_;
}

Result<std::optional<BatchOutcome>> ExperimentRun::complete_batch(Store& store) {
  using R = Result<std::optional<BatchOutcome>>;
  Trainer& t = *trainer_;
  const auto first = t.first_episode_of(t.next_batch());
  const auto n = static_cast<std::uint64_t>(t.episodes_per_batch());
  auto eps = store.episodes(stored.id, first, n);
  if (!eps) return eps.error_value();
  if (eps->size() < n) {  // the accounting ran ahead of the store: follow the store
    if (Status s = reload_batch(store); !s) return s.error_value();
    return std::optional<BatchOutcome>();
  }
  std::vector<EpisodeResult> batch;
  for (auto& e : eps.value()) batch.push_back(std::move(e.episode));
  const std::int64_t behaviour = t.policy_version();
  auto rep = t.complete_batch(batch);
  if (!rep) {
    const ErrorKind kind =
        rep.kind() == ErrorKind::kUnavailable ? ErrorKind::kInternal : rep.kind();
    return R::failure(rep.error(), kind);  // never retried as if the store had failed
  }
  BatchOutcome out{rep.value(), batch_report_to_json(rep.value()), ""};
  nlohmann::json& j = out.report_json;
  int stale = 0;
  nlohmann::json per_version = nlohmann::json::object();
  for (const auto& [v, count] : versions_in_batch_) {
    per_version[std::to_string(v)] = count;
    if (v != behaviour) stale += count;
  }
  j["episodes_per_policy_version"] = per_version;
  j["stale_episodes"] = stale;
  // How fast the workers delivered this batch, from its first arrival to its last (episodes
  // replayed from the store at a restart do not count): the service's throughput, for operators
  // and scripts/bench.
  std::string rate;
  if (live_arrivals_ >= 2) {
    const double span_s = std::chrono::duration<double>(last_arrival_ - first_arrival_).count();
    if (span_s > 0) {
      j["arrival_episodes_per_s"] = static_cast<double>(live_arrivals_ - 1) / span_s;
      std::ostringstream os;
      os << ", " << std::fixed << std::setprecision(1) << j["arrival_episodes_per_s"].get<double>()
         << " episodes/s arrived";
      rate = os.str();
    }
  }
  live_arrivals_ = 0;
  clear_stored();
  versions_in_batch_.clear();
  ordered_in_batch_.clear();
  const BatchReport& r = out.report;
  out.log_line = "batch " + std::to_string(r.batch + 1) + "/" +
                 std::to_string(config_.training.max_batches) + " return " +
                 std::to_string(r.summary.return_mean) + ", LSPI " +
                 std::to_string(r.lspi_iterations) + " it, " + std::to_string(r.samples) +
                 " samples, " + std::to_string(stale) + " stale" + rate;
  return std::optional<BatchOutcome>(std::move(out));
}

}  // namespace activesense::learner
