// The learner's loop, its submissions and its store transactions; see learner.hpp.
#include "learner.hpp"

#include <algorithm>
#include <fstream>
#include <iostream>
#include <thread>
#include <utility>

#include "heartbeat_thread.hpp"
#include "wire/submission_fingerprint.hpp"

namespace activesense::learner {

using wire::ExperimentState;

void Learner::log(const std::string& m) { std::cerr << "activesense-learner: " << m << '\n'; }

Status Learner::write_text(const std::filesystem::path& p, const std::string& text) {
  const auto tmp = p.string() + ".tmp";
  {
    std::ofstream out(tmp);
    if (!out) return error_status("cannot write " + tmp, ErrorKind::kUnavailable);
    out << text << '\n';
    if (!out) return error_status("error writing " + tmp, ErrorKind::kUnavailable);
  }
  std::error_code ec;
  std::filesystem::rename(tmp, p, ec);  // whole file or nothing
  return ec ? error_status("cannot rename " + tmp + ": " + ec.message(), ErrorKind::kUnavailable)
            : ok_status();
}

std::filesystem::path Learner::experiment_dir(const wire::ExperimentId& id) const {
  return std::filesystem::path(options_.state_dir) / "experiments" / id.str();
}

Learner::Learner(Options o)
    : options_(std::move(o)),
      // Order ids must not repeat across restarts: workers skip orders they have seen.
      scheduler_({options_.worker_timeout_s, options_.lease_s, options_.episodes_per_order, 2},
                 static_cast<std::uint64_t>(std::chrono::duration_cast<std::chrono::microseconds>(
                                                std::chrono::system_clock::now().time_since_epoch())
                                                .count())) {}

Result<std::unique_ptr<Learner>> Learner::create(const Options& o) {
  using R = Result<std::unique_ptr<Learner>>;
  // Experiment files are checked whole before anything is stored or published.
  std::vector<Submission> files;
  for (const auto& path : o.experiment_files) {
    auto s = submission_from_file(path);
    if (!s) return s.error_value();
    files.push_back(std::move(s.value()));
  }
  std::unique_ptr<Learner> l(new Learner(o));
  std::error_code ec;
  std::filesystem::create_directories(o.state_dir, ec);
  if (ec) return R::failure("cannot create state directory " + o.state_dir + ": " + ec.message());
  auto store = Store::open((std::filesystem::path(o.state_dir) / "samples.sqlite").string());
  if (!store) return store.error_value();
  l->store_ = std::move(store.value());
  auto evaluations =
      EvaluationStore::open((std::filesystem::path(o.state_dir) / "evaluation.sqlite").string());
  if (!evaluations) return evaluations.error_value();
  l->evaluation_store_ = std::move(evaluations.value());
  if (const auto dropped = l->store_->dropped_at_open(); dropped > 0)
    log("the store had " + std::to_string(dropped) +
        " episodes whose samples were lost (a power loss?); they will be run again");
  auto p = dds::Participant::create(o.domain);
  if (!p) return p.error_value();
  l->participant_ = std::move(p.value());
  auto& P = *l->participant_;
  auto gc = dds::GuardCondition::create(P);
  if (!gc) return gc.error_value();
  l->arrivals_ = std::move(gc.value());
  l->inbox_.set_wake(&l->arrivals_);
  auto e = dds::open_reader<activesense_msg_Experiment>(P);
  // Episodes and heartbeats come from every worker's partition, each telling its sender.
  auto ep = dds::open_reader<activesense_msg_EpisodeResult>(
      P, [raw = l.get()](dds_entity_t reader) { raw->inbox_.take(reader); },
      wire::kWorkerPartitions, &l->inbox_.senders());
  auto hb = service::WorkerBeats::open(P);
  auto ack = dds::open_reader<activesense_msg_Ack>(P);
  auto po = dds::open_writer<activesense_msg_Policy>(P);
  auto br = dds::open_writer<activesense_msg_BatchReport>(P);
  auto ev = dds::open_writer<activesense_msg_Evaluation>(P);
  auto st = dds::open_writer<activesense_msg_ExperimentStatus>(P);
  auto hbo = dds::open_writer<activesense_msg_Heartbeat>(P, wire::kLearnerPartition);
  for (const std::string* err :
       {e ? nullptr : &e.error(), ep ? nullptr : &ep.error(), hb ? nullptr : &hb.error(),
        ack ? nullptr : &ack.error(), po ? nullptr : &po.error(), br ? nullptr : &br.error(),
        ev ? nullptr : &ev.error(), st ? nullptr : &st.error(), hbo ? nullptr : &hbo.error()})
    if (err) return R::failure(*err, ErrorKind::kUnavailable);
  l->experiments_in_ = std::move(e.value());
  l->episodes_in_ = std::move(ep.value());
  l->heartbeats_in_.emplace(std::move(hb.value()));
  l->acks_in_ = std::move(ack.value());
  l->policies_out_ = std::move(po.value());
  l->reports_out_ = std::move(br.value());
  l->evaluations_out_ = std::move(ev.value());
  l->status_out_ = std::move(st.value());
  l->heartbeat_out_ = std::move(hbo.value());
  auto ws = dds::WaitSet::create(P);
  if (!ws) return ws.error_value();
  l->waitset_ = std::move(ws.value());
  for (dds_entity_t r : {l->experiments_in_.get(), l->heartbeats_in_->get()})
    if (Status s = l->waitset_.attach(r); !s) return s.error_value();
  if (Status s = l->waitset_.attach(l->arrivals_); !s) return s.error_value();

  auto stored = l->store_->experiments();
  if (!stored) return stored.error_value();
  for (const auto& s : stored.value()) {
    if (s.released) continue;  // another learner's now
    if (s.state != ExperimentState::kRunning) {
      l->track(s);  // its results go out again until acknowledged
      continue;
    }
    log("resuming experiment '" + s.id.str() + "' from the store");
    if (Status r = l->start_run(s, true); !r)
      log("cannot resume '" + s.id.str() + "': " + r.error());
  }
  for (std::size_t i = 0; i < files.size(); ++i)
    if (Status s = l->accept(files[i]); !s) return s.error_value(o.experiment_files[i] + ": ");
  return R(std::move(l));
}

void Learner::claimed(const wire::Experiment& e) {
  const bool mine = e.learner_id == wire::kAnyLearner || e.learner_id == options_.learner_id;
  if (!mine) return release(e);
  if (e.state == ExperimentState::kStopped) return stop_run(e);
  if (Status s = accept({e.id, e.config_json, e.warm_start_json, e.learner_id, e.attempt}); !s)
    log("experiment '" + e.id.str() + "': " + s.error());
}

void Learner::release(const wire::Experiment& e) {
  if (open_) commit(Clock::now());
  std::optional<StoredExperiment> held;
  if (auto it = runs_.find(e.id.str()); it != runs_.end()) {
    held = it->second->stored;
  } else if (auto k = store_->experiment(e.id); k && k->has_value()) {
    held = **k;
  }
  // Not ours, released already, or a sample older than our claim: nothing changes.
  if (!held || held->released || e.attempt < held->attempt) return;
  if (Status s =
          with_retries([&] { return store_->set_claim(e.id, held->claim, held->attempt, true); });
      !s)
    log("experiment '" + e.id.str() + "': cannot record its release (" + s.error() +
        "); a restarted learner resumes it until it hears the claim again");
  if (auto it = runs_.find(e.id.str()); it != runs_.end()) {
    end_leases(*it->second);
    runs_.erase(it);
  }
  deliveries_.erase(e.id.str());
  released_.insert(e.id.str());
  log("experiment '" + e.id.str() + "' (attempt " + std::to_string(held->attempt) +
      ") is released: " +
      (e.learner_id.empty() ? std::string("unassigned")
                            : "learner '" + e.learner_id + "' runs it") +
      " from attempt " + std::to_string(e.attempt));
}

void Learner::stop_run(const wire::Experiment& e) {
  const auto it = runs_.find(e.id.str());
  if (it == runs_.end() || !it->second->running()) return;  // nothing of it runs here
  ExperimentRun& r = *it->second;
  if (e.attempt < r.stored.attempt) return;  // an older sample
  if (open_) commit(Clock::now());
  log("experiment '" + e.id.str() + "' stopped on request");
  if (e.attempt > r.stored.attempt) {
    r.stored.attempt = e.attempt;
    if (Status s =
            with_retries([&] { return store_->set_claim(e.id, e.learner_id, e.attempt, false); });
        !s)
      log(s.error());
    track(r.stored);
  }
  r.stored.state = ExperimentState::kStopped;
  r.stored.error = "stopped on request";
  end_leases(r);
  if (Status s = with_retries(
          [&] { return store_->set_state(e.id, ExperimentState::kStopped, r.stored.error); });
      !s)
    log("experiment '" + e.id.str() + "': cannot record that it stopped (" + s.error() + ")");
  publish_status(r);
}

// Every order of the run ends (its workers have room for others' orders again).
void Learner::end_leases(ExperimentRun& r) {
  scheduler_.release_all(r.leases);
  if (r.evaluation) scheduler_.release_all(r.evaluation->leases);
}

Status Learner::adopt_attempt(StoredExperiment& e, const Submission& s) {
  if (Status st = with_retries([&] { return store_->set_claim(e.id, s.claim, s.attempt, false); });
      !st)
    return st.error_value("cannot store the claim: ");
  log("experiment '" + e.id.str() + "': attempt " + std::to_string(s.attempt) + " (was " +
      std::to_string(e.attempt) + ")");
  e.attempt = s.attempt;
  e.claim = s.claim;
  e.released = false;
  released_.erase(e.id.str());
  track(e);
  return ok_status();
}

void Learner::track(const StoredExperiment& e) {
  if (e.released || e.claim == wire::kAnyLearner) {
    deliveries_.erase(e.id.str());
    return;
  }
  Delivery d{e.id, e.attempt, 0, false};
  auto reports = store_->report_count(e.id);
  auto evaluation = store_->evaluation(e.id);
  if (!reports || !evaluation)
    log("experiment '" + e.id.str() + "': cannot read what it holds to republish");
  if (reports) d.reports = reports.value();
  if (evaluation) d.evaluation = evaluation->has_value();
  // Republished at once: a restarted learner's results reach an API that waits for them.
  last_republish_ = {};
  deliveries_.insert_or_assign(e.id.str(), d);
}

bool Learner::delivered(const Delivery& d) const {
  const auto a = acks_.find(d.id.str());
  if (a == acks_.end()) return d.reports == 0 && !d.evaluation;
  return a->second.batches_stored >= d.reports && (!d.evaluation || a->second.evaluation_stored);
}

namespace {
// The report of the batch the trainer learned last: with the policy learned after it, under the
// experiment's id (the API serves it to robots as it comes), and after the last batch the warm
// start a later experiment can start from.
StoredReport report_after(const ExperimentRun& r, int batch, const nlohmann::json& report_json) {
  PolicyFile policy = r.trainer().policy_file();
  policy.experiment = r.stored.id.str();
  return {batch, report_json.dump(), policy_to_json(policy).dump(),
          r.trainer().finished() ? warm_start_to_json(r.trainer().warm_start()).dump() : ""};
}

// Names the refused submission in the conflict answer, which every waiter on the id reads: only
// the submitter of that configuration treats it as its own refusal (wire/submission_fingerprint).
std::string refused_tag(const Submission& s) {
  return wire::fingerprint_tag(wire::submission_fingerprint(s.config_json, s.warm_start_json));
}
}  // namespace

Status Learner::accept(const Submission& s) {
  // Submissions are rare: what arrived before goes into the store on its own, so a failed
  // experiment write cannot take episodes with it (nor they it).
  if (open_) commit(Clock::now());
  if (auto it = runs_.find(s.id.str()); it != runs_.end()) {
    if (same_experiment(it->second->stored, s)) {
      StoredExperiment& held = it->second->stored;
      if (s.attempt <= held.attempt) return ok_status();  // a re-sent (or older) Experiment
      // A later attempt of ours: the run goes on and everything it sends carries the new one.
      if (Status st = adopt_attempt(held, s); !st) return st;
      publish_status(*it->second);
      return ok_status();
    }
    ++refused_submissions_;
    const std::string e = "conflict: experiment '" + s.id.str() +
                          "' is running with another configuration or warm start; the new one "
                          "was refused (submit it under another id) " +
                          refused_tag(s);
    publish_status(it->second->stored, it->second.get(), e, false);
    return error_status(e, ErrorKind::kConflict);
  }
  const StoredExperiment fresh{
      s.id,    s.config_json, s.warm_start_json, ExperimentState::kRunning, "", 0, s.attempt,
      s.claim, false};
  auto added = with_retries([&] { return store_->add_experiment(fresh); });
  if (!added) return added.error_value("cannot store the experiment: ");
  if (added.value()) {
    log("accepted experiment '" + s.id.str() + "'");
    return start_run(fresh, false);
  }
  // Known from an earlier run of this learner: ended, or resumed already. Say so on the status
  // topic too, so a submitter waiting for it is not left hanging.
  auto known = store_->experiment(s.id);
  if (!known) return known.error_value();
  if (!known->has_value())
    return error_status("store: experiment '" + s.id.str() + "' is neither new nor stored",
                        ErrorKind::kInternal);
  const StoredExperiment& k = **known;
  const std::string state(wire::state_name(k.state));
  if (!same_experiment(k, s)) {
    ++refused_submissions_;
    const std::string e = "conflict: experiment '" + s.id.str() + "' is " + state +
                          " with another configuration or warm start; the new one was refused "
                          "(submit it under another id) " +
                          refused_tag(s);
    publish_status(k, nullptr, e, false);
    return error_status(e, ErrorKind::kConflict);
  }
  if (k.released || s.attempt > k.attempt) {
    if (s.attempt <= k.attempt) return ok_status();  // the attempt this learner let go
    // Claimed again: the store holds its episodes and batches whatever the attempt.
    StoredExperiment again = k;
    if (Status st = adopt_attempt(again, s); !st) return st;
    if (again.state == ExperimentState::kRunning) {
      log("resuming experiment '" + s.id.str() + "' from the store");
      return start_run(again, true);
    }
    publish_status(again, nullptr, "", false);  // ended: its results go out under the attempt
    return ok_status();
  }
  log("experiment '" + s.id.str() + "' is already " + state + "; ignored");
  publish_status(k, nullptr,
                 k.state == ExperimentState::kSucceeded
                     ? "already SUCCEEDED earlier; see the state directory"
                     : k.error,
                 false);
  return ok_status();
}

Status Learner::start_run(const StoredExperiment& stored, bool replay) {
  ++experiments_seen_;
  auto made = ExperimentRun::start(stored, options_.solver_threads);
  if (made) made.value()->require_orders = options_.require_orders;
  if (!made) {
    // Not a run at all: recorded and shown FAILED with the field named, and never resumed.
    StoredExperiment failed = stored;
    failed.state = ExperimentState::kFailed;
    failed.error = made.error();
    log("experiment '" + stored.id.str() + "' failed: " + made.error());
    if (Status s = with_retries(
            [&] { return store_->set_state(stored.id, ExperimentState::kFailed, failed.error); });
        !s)
      log("experiment '" + stored.id.str() + "': cannot record its failure: " + s.error());
    publish_status(failed, nullptr, "", true);
    return made.error_value();
  }
  ExperimentRun& r = *(runs_[stored.id.str()] = std::move(made.value()));
  track(stored);
  if (replay) {
    // Retrying resumes where the last attempt stopped: replay goes on from the trainer's batch.
    if (Status s = with_retries([&] { return r.replay(*store_); }); !s) {
      fail_run(r, s.error());
      return s;
    }
    log("experiment '" + stored.id.str() + "': replayed " +
        std::to_string(r.trainer().next_batch()) + " batches, policy version " +
        std::to_string(r.trainer().policy_version()));
    // Killed between learning a batch and storing its report: the replay has that batch's report
    // (only the last can be missing: a batch's report is stored before the next batch begins).
    auto reports = store_->report_count(stored.id);
    if (r.replayed_report && reports && reports.value() < r.trainer().next_batch()) {
      const StoredReport missing =
          report_after(r, r.trainer().next_batch() - 1, *r.replayed_report);
      if (Status s = with_retries([&] { return store_->add_batch_report(stored.id, missing); });
          !s) {
        fail_run(r, "cannot store the report of batch " + std::to_string(missing.batch + 1) + ": " +
                        s.error());
        return s;
      }
      log("experiment '" + stored.id.str() + "': stored the missing report of batch " +
          std::to_string(missing.batch + 1));
      track(r.stored);
      publish_report(r.stored, missing);
    }
    if (r.trainer().finished()) {
      // Killed after its last batch was learned but before its end was recorded: the replay has
      // the final weights. Record the end now; a trainer past its last batch must not be handed
      // another batch's episodes.
      publish_policy(r);
      record_end(r);
      return ok_status();
    }
  }
  publish_policy(r);
  publish_status(r);
  return ok_status();
}

void Learner::complete_batch(ExperimentRun& r, Clock::time_point now) {
  const auto t0 = Clock::now();
  const double cpu0 = cpu_seconds(CLOCK_THREAD_CPUTIME_ID);
  const double all0 = cpu_seconds(CLOCK_PROCESS_CPUTIME_ID);
  auto outcome = r.complete_batch(*store_);
  stage_cpu_.batch_s += cpu_seconds(CLOCK_PROCESS_CPUTIME_ID) - all0;
  stage_cpu_.batch_main_thread_s += cpu_seconds(CLOCK_THREAD_CPUTIME_ID) - cpu0;
  if (!outcome) {
    if (outcome.kind() == ErrorKind::kUnavailable) return store_failed(r, outcome.error(), now);
    return fail_run(r, outcome.error());
  }
  if (!outcome->has_value()) return;  // the store held less than counted; reloaded
  const BatchOutcome& o = **outcome;
  r.store_failures = 0;
  scheduler_.release_all(r.leases);
  const int batch = o.report.batch;
  const StoredReport report = report_after(r, batch, o.report_json);
  // The report is the one record of this batch besides its episodes; without it memory (the
  // trainer has learned) and store would disagree, so the experiment ends rather than go on.
  if (Status s = with_retries([&] { return store_->add_batch_report(r.stored.id, report); }); !s)
    return fail_run(
        r, "cannot store the report of batch " + std::to_string(batch + 1) + ": " + s.error());
  if (auto d = deliveries_.find(r.stored.id.str()); d != deliveries_.end())
    d->second.reports = std::max(d->second.reports, batch + 1);
  publish_policy(r);
  publish_report(r.stored, report);
  const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  const std::string& id = r.stored.id.str();
  log("experiment '" + id + "': " + o.log_line + ", " + std::to_string(ms) + " ms");
  if (!r.trainer().finished()) {
    const auto dir = experiment_dir(r.stored.id);
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
    if (Status s =
            write_text(dir / "policy.json", policy_to_json(r.trainer().policy_file()).dump(2));
        !s)
      log(s.error());  // the next batch writes it again
    return publish_status(r);
  }
  record_end(r);
}

void Learner::record_end(ExperimentRun& r) {
  const auto dir = experiment_dir(r.stored.id);
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  // The end: its files are the experiment's results, so failing to write them fails it.
  if (Status s = write_text(dir / "policy.json", policy_to_json(r.trainer().policy_file()).dump(2));
      !s)
    return fail_run(r, s.error());
  if (Status s =
          write_text(dir / "warm_start.json", warm_start_to_json(r.trainer().warm_start()).dump());
      !s)
    return fail_run(r, s.error());
  if (start_evaluation(r)) return;
  record_succeeded(r);
}

void Learner::record_succeeded(ExperimentRun& r) {
  const std::string& id = r.stored.id.str();
  if (Status s = with_retries(
          [&] { return store_->set_state(r.stored.id, ExperimentState::kSucceeded, ""); });
      !s)
    return fail_run(r, "cannot record the end: " + s.error());
  r.stored.state = ExperimentState::kSucceeded;
  log("experiment '" + id + "' " + std::string(wire::state_name(r.stored.state)));
  publish_status(r);
}

Status Learner::publish_evaluation(ExperimentRun& r, const std::string& results_json) {
  if (Status s = with_retries([&] { return store_->add_evaluation(r.stored.id, results_json); });
      !s)
    return s.error_value("cannot store the evaluation: ");
  if (auto d = deliveries_.find(r.stored.id.str()); d != deliveries_.end())
    d->second.evaluation = true;
  publish_evaluation_message(r.stored, results_json);
  return ok_status();
}

void Learner::assign_work(ExperimentRun& r, Clock::time_point now) {
  scheduler_.expire(r.leases, now);
  if (r.reload_due || now < r.orders_wait_until) return;
  scheduler_.raise_order_ids(
      static_cast<std::uint64_t>(std::chrono::duration_cast<std::chrono::microseconds>(
                                     std::chrono::system_clock::now().time_since_epoch())
                                     .count()));
  const auto orders = scheduler_.plan(
      r.leases, r.scan_from(), r.batch_end(), [&r](std::uint64_t i) { return r.is_stored(i); }, now,
      [this](const std::string& worker) { return order_writer(worker) != nullptr; });
  for (const auto& o : orders)
    if (send_order(r, o)) {
      scheduler_.sent(r.leases, o, now);
      r.ordered(o);
    }
}

void Learner::fail_run(ExperimentRun& r, const std::string& error) {
  if (open_) commit(Clock::now());  // the failure is recorded outside any episodes' transaction
  if (!r.running()) return;
  log("experiment '" + r.stored.id.str() + "' failed: " + error);
  r.stored.state = ExperimentState::kFailed;
  r.stored.error = error;
  scheduler_.release_all(r.leases);
  if (r.evaluation) scheduler_.release_all(r.evaluation->leases);
  if (Status s = with_retries(
          [&] { return store_->set_state(r.stored.id, ExperimentState::kFailed, error); });
      !s)
    log("experiment '" + r.stored.id.str() + "': cannot record its failure (" + s.error() +
        "); the store still says RUNNING, so a restarted learner tries it again");
  publish_status(r);
}

Status Learner::run(const std::atomic<bool>& stop, bool exit_when_done) {
  log("state directory " + options_.state_dir + ", DDS domain " +
      std::to_string(options_.domain.domain_id) + " on " + dds::network_text(options_.domain));
  // Beats from a thread of their own: a long LSPI solve or a replay after a re-claim must not look
  // like a dead learner to the API, which would re-queue its experiments.
  const std::atomic<std::uint64_t> no_episodes{0};
  const service::HeartbeatThread beats(heartbeat_out_, options_.learner_id, wire::Role::kLearner,
                                       kHeartbeatInterval_s, no_episodes,
                                       [](const std::string& m) { log(m); });
  auto last_progress = Clock::now();
  bool timed_out = true;  // the last wait ended without a wake-up
  while (!stop.load()) {
    const auto now = Clock::now();
    take_experiments();
    take_heartbeats(now);
    take_acks();
    // Arrivals go into the store in transactions of up to kCommitEvery: under a stream of
    // episodes every wake-up finds only a few, and a commit per wake-up rewrote the same B-tree
    // pages each time (a commit writes whole 16 kB pages to the WAL).
    store_arrivals(now, timed_out);
    if (open_ && now - opened_ >= kCommitEvery) commit(now);
    drop_silent_order_writers(now);
    // (Ended experiments with results to deliver count as seen: a restart may hold only those.)
    bool all_ended = experiments_seen_ > 0 || !deliveries_.empty();
    const bool progress_due =
        now - last_progress > std::chrono::duration<double>(options_.status_interval_s);
    for (auto& [id, run] : runs_) {
      ExperimentRun& r = *run;
      if (!r.running()) continue;
      all_ended = false;
      if (r.evaluation) {  // training is over: its phases
        step_evaluation(r, now, progress_due);
        continue;
      }
      if (r.reload_due) {
        if (Status s = r.reload_batch(*store_); !s)
          store_failed(r, s.error(), now);
        else
          r.reload_due = false;
      }
      if (!r.reload_due && r.batch_complete()) {
        commit(now);  // a batch learns from stored data
        if (!r.reload_due && r.batch_complete()) complete_batch(r, now);
      }
      if (r.running()) assign_work(r, now);
      // Progress inside a batch, for submit-dds --wait and operators; reported counts are
      // committed ones.
      const std::uint64_t rejected = r.stored.rejected + rejected_unknown_ + r.unordered;
      if (progress_due && !open_ &&
          (r.stored_in_batch() != r.reported_in_batch || rejected != r.reported_rejected)) {
        r.reported_in_batch = r.stored_in_batch();
        r.reported_rejected = rejected;
        publish_status(r);
      }
    }
    if (progress_due) last_progress = now;
    republish(now);
    for (const auto& [id, d] : deliveries_)
      if (!delivered(d)) all_ended = false;
    if (exit_when_done && all_ended) break;
    // Sleep until something arrives, or the open transaction is due; the timeout also bounds
    // lease checks and heartbeats.
    double wait_s =
        inbox_.quiet() ? 0.02 : std::chrono::duration<double>(Inbox::kDrainEvery).count();
    if (open_)
      wait_s =
          std::clamp(std::chrono::duration<double>(opened_ + kCommitEvery - Clock::now()).count(),
                     0.0, wait_s);
    timed_out = !waitset_.wait(wait_s);
  }
  commit(Clock::now());
  // An exiting learner's last results reach the readers it has (the API, a waiting submitter).
  if (Status s = evaluations_out_.wait_for_acks(2.0); !s) log(s.error());
  log("stopping");
  return ok_status();
}

}  // namespace activesense::learner
