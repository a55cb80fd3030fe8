// The learner's ingest on the main thread: what the inbox collected goes into the store's open
// transaction (checked by its run, stored in place, counted, its lease ended), and what a lost
// transaction undoes: the store has rolled it back whole, so every run with episodes in it
// reloads its batch accounting from the store, and the episodes are handed out again. The hot
// path of scripts/bench_services `ingest`: per episode a map look-up, the run's checks, one
// SQLite insert and a lease look-up; failures cost nothing until they happen.
#include "learner.hpp"

namespace activesense::learner {

void Learner::store_arrivals(Clock::time_point now, bool timed_out) {
  const auto& arrived = inbox_.collect(episodes_in_.get(), timed_out);
  // Nothing to store and nothing pending (each drain writes its payload): no clock reads either.
  // Thread CPU-clock reads are system calls here (two per drain, and most drains of a quiet
  // learner find nothing).
  if (arrived.empty()) return inbox_.recycle();
  // A sample the in-place reader cannot read (a writer that does not send XCDR1 in this machine's
  // byte order, e.g. an XCDR2 data representation, or bytes not laid out as it expects) is served
  // by Cyclone's deserialiser, correct but slower: said, at doubling counts, so that a fleet of
  // such writers does not go unnoticed. tests/services/distributed_test.cpp reads this line.
  if (const std::size_t d = inbox_.deserialised(); d >= 2 * deserialised_logged_ && d > 0) {
    log(std::to_string(d) +
        " episodes so far could not be read in place (not XCDR1 in this machine's byte order, or "
        "not laid out as the reader expects) and were deserialised by Cyclone (correct, slower)");
    deserialised_logged_ = d;
  }
  const double cpu0 = cpu_seconds(CLOCK_THREAD_CPUTIME_ID);
  for (std::size_t i = 0; i < arrived.size(); ++i) {
    Status stored = ok_status();
    if (!open_) {
      stored = store_->begin();
      open_ = true;
      opened_ = now;
    }
    if (stored)
      stored =
          handle_episode(arrived[i]->message, *arrived[i]->decoded, arrived[i]->sender, now);
    if (!stored) {
      // The rest of this drain is dropped with the transaction: their leases end, so they are
      // re-issued, and their runs count the failure.
      for (std::size_t j = i; j < arrived.size(); ++j) {
        const auto& v = *arrived[j]->decoded;
        if (!v) continue;  // never stored, never leased
        const auto it = runs_.find(v->facts.experiment_id);
        if (it == runs_.end()) continue;
        it->second->uncommitted = true;
        scheduler_.end_lease(it->second->leases, v->facts.episode_index);
      }
      abandon_transaction(stored.error(), now);
      break;
    }
  }
  const double cpu1 = cpu_seconds(CLOCK_THREAD_CPUTIME_ID);
  stage_cpu_.store_s += cpu1 - cpu0;
  // The store reads the messages' arrays in place: write them before the buffers are reused.
  if (open_)
    if (Status s = store_->write_payload(); !s) abandon_transaction(s.error(), now);
  stage_cpu_.commit_s += cpu_seconds(CLOCK_THREAD_CPUTIME_ID) - cpu1;
  inbox_.recycle();
}

Status Learner::handle_episode(const activesense_msg_EpisodeResult& msg,
                               const Result<wire::EpisodeView>& decoded, const std::string& sender,
                               Clock::time_point) {
  // Checked in place (no copy) by the inbox; the store writes the sample's arrays as they came.
  if (!decoded) {
    const auto it =
        msg.experiment_id ? runs_.find(std::string_view(msg.experiment_id)) : runs_.end();
    if (it == runs_.end()) return reject(nullptr, decoded.error());
    if (!it->second->running()) return ok_status();  // late arrivals after the end change nothing
    if (Status s = reject(it->second.get(), decoded.error()); !s) {
      it->second->uncommitted = true;
      return s;
    }
    return ok_status();
  }
  const wire::EpisodeFacts& m = decoded->facts;
  const auto it = runs_.find(m.experiment_id);
  if (it == runs_.end()) {
    // Late episodes of an experiment released to another learner change nothing here.
    if (released_.count(m.experiment_id) > 0) return ok_status();
    return reject(nullptr,
                  "unknown experiment '" + std::string(m.experiment_id) + "'");  // counted only
  }
  ExperimentRun& r = *it->second;
  // The partition names the sender (in the secure mode, by the permissions of its identity; in
  // the plain mode as the sender chose: a consistency check only). A sample claiming another
  // worker is refused before any order is looked at, training or evaluation alike.
  if (m.worker_id != sender) {
    if (!r.running()) return ok_status();  // late arrivals after the end change nothing
    const std::string why = "worker_id '" + std::string(m.worker_id) + "' sent by " +
                            (sender.empty() ? std::string("a writer in no worker's partition")
                                            : "worker '" + sender + "' (its partition " +
                                                  wire::worker_partition(sender) + ")");
    if (Status s = reject(&r, why); !s) {
      r.uncommitted = true;
      return s;
    }
    return ok_status();
  }
  // An evaluation task's episode (possibly facts only) never enters the training store, A or b;
  // the evaluation phase takes it.
  if (m.task != 0) return evaluation_arrival(r, m);
  std::string why;
  switch (r.check(m, why)) {
    case ExperimentRun::Verdict::kIgnore:
      return ok_status();
    case ExperimentRun::Verdict::kReject:
      if (Status s = reject(&r, why); !s) {
        r.uncommitted = true;
        return s;
      }
      return ok_status();
    case ExperimentRun::Verdict::kUnordered:
      ++r.unordered;
      log_sample("experiment '" + r.stored.id.str() + "': not stored (late or unordered): " + why);
      return ok_status();
    case ExperimentRun::Verdict::kStore:
      break;
  }
  auto added = store_->add_episode_in_place(decoded.value());
  if (!added) {
    r.uncommitted = true;
    return added.error_value();
  }
  if (!added.value()) return ok_status();  // a copy of one stored: dropped by the store's key
  r.counted(m, Clock::now());
  scheduler_.end_lease(r.leases, m.episode_index);
  return ok_status();
}

void Learner::log_sample(const std::string& m) {
  // Counted by the message without its numbers: a sender choosing a new index, version, seed or
  // id for each sample makes no new message. The digits of ids go too (review of #17), so lines of
  // the same shape from workers or runs whose ids differ only in digits share one count: a flood
  // by one worker thins another's identical refusals. Kept so, since the ids a sample names are
  // the sender's to choose.
  std::string kind;
  kind.reserve(m.size());
  for (const char c : m)
    if (c < '0' || c > '9')
      kind += c;
    else if (kind.empty() || kind.back() != '#')
      kind += '#';
  if (const auto line = sample_log_.occurred(kind)) log(service::counted_line(m, *line));
}

Status Learner::reject(ExperimentRun* run, const std::string& why) {
  if (run == nullptr) {
    ++rejected_unknown_;
    log_sample("rejected a sample: " + why);
    return ok_status();
  }
  ++run->stored.rejected;
  log_sample("experiment '" + run->stored.id.str() + "': rejected a sample: " + why);
  // The status follows with the next progress report: a flood of bad samples costs no file
  // write each. The count is written whole, so a write lost with a transaction is made good by
  // the next.
  return store_->set_rejected(run->stored.id, run->stored.rejected);
}

void Learner::commit(Clock::time_point now) {
  if (!open_) return;
  open_ = false;
  const double cpu0 = cpu_seconds(CLOCK_THREAD_CPUTIME_ID);
  const Status committed = store_->commit();
  stage_cpu_.commit_s += cpu_seconds(CLOCK_THREAD_CPUTIME_ID) - cpu0;
  if (!committed) return abandon_transaction(committed.error(), now);
  for (auto& [id, r] : runs_)
    if (r->uncommitted) {
      r->uncommitted = false;
      r->store_failures = 0;
    }
}

void Learner::abandon_transaction(const std::string& error, Clock::time_point now) {
  open_ = false;
  if (Status s = store_->rollback(); !s) log(s.error());
  log("a store transaction was lost (" + error + "); its episodes will be run again");
  for (auto& [id, r] : runs_)
    if (r->uncommitted) {
      // Forget what the store does not hold; if even reading fails, the loop tries again.
      if (Status s = r->reload_batch(*store_); !s) {
        log("experiment '" + r->stored.id.str() + "': " + s.error());
        r->reload_due = true;
      }
      r->uncommitted = false;
      store_failed(*r, error, now);
    }
}

void Learner::store_failed(ExperimentRun& r, const std::string& error, Clock::time_point now) {
  if (!r.running()) return;
  if (++r.store_failures >= kStoreAttempts)
    return fail_run(r, "the store failed " + std::to_string(r.store_failures) +
                           " times in a row, the last time: " + error);
  const auto wait = kStoreBackoff * (1 << (r.store_failures - 1));
  r.orders_wait_until = now + wait;
  log("experiment '" + r.stored.id.str() + "': store failure " + std::to_string(r.store_failures) +
      " of " + std::to_string(kStoreAttempts) + "; orders resume in " +
      std::to_string(wait.count()) + " ms");
}

}  // namespace activesense::learner
