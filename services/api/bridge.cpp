// The API's DDS bridge; see bridge.hpp.
#include "bridge.hpp"

#include <iostream>

#include "assignment.hpp"

namespace activesense::api {
namespace {

void log(const std::string& m) { std::cerr << "activesense-api: " << m << '\n'; }

// The claim as published, to tell a changed one from a repeat.
std::string claim_key(const ExperimentRow& r) {
  return r.learner_id + "|" + std::to_string(r.attempts) + "|" +
         std::string(wire::state_name(r.state));
}

}  // namespace

Result<std::unique_ptr<Bridge>> Bridge::create(BridgeOptions o, ResultsDb& db, Metrics& m) {
  using R = Result<std::unique_ptr<Bridge>>;
  std::unique_ptr<Bridge> b(new Bridge);
  b->options_ = std::move(o);
  b->db_ = &db;
  b->metrics_ = &m;
  b->started_ = Clock::now();
  auto p = dds::Participant::create(b->options_.domain);
  if (!p) return p.error_value("DDS: ");
  b->participant_ = std::move(p.value());
  dds::Participant& part = *b->participant_;
  auto ew = dds::open_writer<activesense_msg_Experiment>(part);
  if (!ew) return ew.error_value("DDS: ");
  b->experiments_ = std::move(ew.value());
  auto aw = dds::open_writer<activesense_msg_Ack>(part);
  if (!aw) return aw.error_value("DDS: ");
  b->acks_ = std::move(aw.value());
  // One heartbeat reader per partition: the partition, granted per role (and per worker) in the
  // secure mode, says who is beating; the message's role and id must agree with it.
  auto hl = dds::open_reader<activesense_msg_Heartbeat>(part, {}, wire::kLearnerPartition);
  if (!hl) return hl.error_value("DDS: ");
  b->learner_beats_ = std::move(hl.value());
  // Workers' beats through a reader per worker partition (service::WorkerBeats), so that no
  // identity can displace another's.
  auto hw = service::WorkerBeats::open(part);
  if (!hw) return hw.error_value("DDS: ");
  b->worker_beats_.emplace(std::move(hw.value()));
  auto sr = dds::open_reader<activesense_msg_ExperimentStatus>(part);
  if (!sr) return sr.error_value("DDS: ");
  b->statuses_ = std::move(sr.value());
  auto rr = dds::open_reader<activesense_msg_BatchReport>(part);
  if (!rr) return rr.error_value("DDS: ");
  b->reports_ = std::move(rr.value());
  auto vr = dds::open_reader<activesense_msg_Evaluation>(part);
  if (!vr) return vr.error_value("DDS: ");
  b->evaluations_ = std::move(vr.value());
  auto g = dds::GuardCondition::create(part);
  if (!g) return g.error_value("DDS: ");
  b->wake_ = std::make_unique<dds::GuardCondition>(std::move(g.value()));
  auto ws = dds::WaitSet::create(part);
  if (!ws) return ws.error_value("DDS: ");
  b->waitset_ = std::make_unique<dds::WaitSet>(std::move(ws.value()));
  for (dds_entity_t r : {b->learner_beats_.get(), b->worker_beats_->get(), b->statuses_.get(),
                         b->reports_.get(), b->evaluations_.get()})
    if (Status s = b->waitset_->attach(r); !s) return s.error_value("DDS: ");
  if (Status s = b->waitset_->attach(*b->wake_); !s) return s.error_value("DDS: ");
  return R(std::move(b));
}

Bridge::~Bridge() = default;

double Bridge::now_s() const {
  return std::chrono::duration<double>(Clock::now() - started_).count();
}

void Bridge::notify(const std::string& id) {
  {
    std::lock_guard lock(mutex_);
    changed_.insert(id);
  }
  wake_->raise();
}

void Bridge::run(const std::atomic<bool>& stop) {
  republish_all();
  double last_plan = -1e9;
  while (!stop.load()) {
    waitset_->wait(options_.tick_s);
    wake_->lower();
    read_heartbeats();
    read_statuses();
    read_reports();
    read_evaluations();
    bool changed;
    {
      std::lock_guard lock(mutex_);
      changed = !changed_.empty();
    }
    if (changed || now_s() - last_plan >= options_.tick_s) {
      plan();
      last_plan = now_s();
    }
  }
}

void Bridge::read_heartbeats() {
  const double now = now_s();
  std::vector<ProcessRow> to_record;
  std::vector<std::string> refusals;
  // sender: the worker whose partition a worker beat came in ("" for none); unused for learners.
  const auto handle = [&](const activesense_msg_Heartbeat& m, wire::Role role,
                          const std::string& sender) {
    auto h = wire::decode_heartbeat(m);
    if (!h) {
      metrics_->record_sample("Heartbeat", "refused");
      return;
    }
    // A learner is whoever beats in the learners' partition; a worker is the worker whose
    // partition it beats in. Anything else (a worker claiming to be a learner or another
    // worker) is refused: assignment would hand experiments to a phantom.
    if (h->role != role || (role == wire::Role::kWorker && h->process_id != sender)) {
      metrics_->record_sample("Heartbeat", "refused");
      std::lock_guard lock(mutex_);
      if (refused_.size() < kMaxRefusedLogged &&
          refused_
              .insert(sender + "\n" + h->process_id +
                      (h->role == wire::Role::kLearner ? "\nL" : "\nW"))
              .second)
        refusals.push_back("refused heartbeats of '" + h->process_id + "' as a " +
                           (h->role == wire::Role::kLearner ? "learner" : "worker") + ", sent in " +
                           (role == wire::Role::kLearner ? std::string("the learners' partition")
                            : sender.empty()             ? std::string("no worker's partition")
                                                         : "worker '" + sender + "''s partition") +
                           " (logged once)");
      return;
    }
    metrics_->record_sample("Heartbeat", "accepted");
    std::lock_guard lock(mutex_);
    auto [it, fresh] = seen_.try_emplace(h->process_id);
    Seen& s = it->second;
    const std::string at = now_rfc3339();
    if (fresh) {
      s.first_seen_s = s.rate_from_s = now;
      s.first_seen_at = at;
      s.rate_episodes = h->episodes_done;
    }
    s.role = h->role;
    s.last_seen_s = now;
    s.last_seen_at = at;
    s.sequence_number = h->sequence_number;
    s.episodes_done = h->episodes_done;
    if (now - s.rate_from_s >= 1.0) {
      const double done = h->episodes_done >= s.rate_episodes
                              ? static_cast<double>(h->episodes_done - s.rate_episodes)
                              : 0.0;
      s.episodes_per_s = done / (now - s.rate_from_s);
      s.rate_from_s = now;
      s.rate_episodes = h->episodes_done;
    }
    if (now - s.last_recorded_s >= 5.0) {
      s.last_recorded_s = now;
      to_record.push_back({h->process_id, h->role == wire::Role::kLearner ? "learner" : "worker",
                           static_cast<std::int64_t>(h->sequence_number),
                           static_cast<std::int64_t>(h->episodes_done), s.first_seen_at, at});
    }
  };
  (void)learner_beats_.take(
      [&](const activesense_msg_Heartbeat& m) { handle(m, wire::Role::kLearner, ""); }, 256);
  const Status opened =
      worker_beats_->take([&](const activesense_msg_Heartbeat& m, const std::string& sender) {
        handle(m, wire::Role::kWorker, sender);
      });
  if (!opened)
    if (const auto line = log_repeats_.occurred(opened.error()))
      refusals.push_back(service::counted_line(opened.error(), *line));
  for (const std::string& r : refusals) log(r);
  for (const ProcessRow& p : to_record)
    if (Status s = db_->record_process(p); !s) log("cannot record process: " + s.error());
}

void Bridge::read_statuses() {
  std::vector<wire::ExperimentStatus> got;
  (void)statuses_.take([&](const activesense_msg_ExperimentStatus& m) {
    auto s = wire::decode_status(m);
    if (!s) {
      metrics_->record_sample("ExperimentStatus", "refused");
      return;
    }
    got.push_back(std::move(s.value()));
  });
  for (const wire::ExperimentStatus& s : got) {
    auto row = db_->experiment(s.experiment.str());
    if (!row || !row.value()) {
      metrics_->record_sample("ExperimentStatus", "ignored");
      continue;
    }
    StatusUpdate u;
    u.state = s.state;
    u.phase = std::string(wire::phase_name(s.phase));
    u.batches_done = s.batches_done;
    u.phase_episodes_done = static_cast<std::int64_t>(s.phase_episodes_done);
    u.phase_episodes_total = static_cast<std::int64_t>(s.phase_episodes_total);
    u.policy_version = s.policy_version;
    u.episodes_stored = static_cast<std::int64_t>(s.episodes_stored);
    u.rejected_samples = static_cast<std::int64_t>(s.rejected_samples);
    u.unordered_samples = static_cast<std::int64_t>(s.unordered_samples);
    u.error = s.error;
    auto r = db_->apply_status(s.experiment.str(), s.learner_id, s.attempt, u);
    if (!r) {
      log("cannot apply a status of " + s.experiment.str() + ": " + r.error());
      continue;
    }
    if (r.value() != ChangeOutcome::kDone) {
      metrics_->record_sample("ExperimentStatus", "ignored");
      continue;
    }
    metrics_->record_sample("ExperimentStatus", "accepted");
    // The counters grow by what the learner newly reports; a lower count (a new attempt's) adds
    // nothing.
    const ExperimentRow& before = *row.value();
    const auto grew = [](std::int64_t now, std::int64_t was) {
      return static_cast<std::uint64_t>(now > was ? now - was : 0);
    };
    metrics_->add_episodes(grew(u.episodes_stored, before.episodes_stored),
                           grew(u.rejected_samples, before.rejected_samples),
                           grew(u.unordered_samples, before.unordered_samples));
    if (wire::is_final(s.state)) notify(s.experiment.str());
  }
}

void Bridge::read_reports() {
  std::vector<wire::BatchReport> got;
  (void)reports_.take([&](const activesense_msg_BatchReport& m) {
    auto r = wire::decode_batch_report(m);
    if (!r) {
      metrics_->record_sample("BatchReport", "refused");
      log("refused a batch report: " + r.error());
      return;
    }
    got.push_back(std::move(r.value()));
  });
  std::set<std::string> to_ack;
  for (const wire::BatchReport& r : got) {
    auto row = db_->experiment(r.experiment.str());
    if (!row || !row.value() || row.value()->learner_id != r.learner_id ||
        row.value()->attempts != r.attempt ||
        row.value()->state == wire::ExperimentState::kPending) {
      metrics_->record_sample("BatchReport", "ignored");
      log("ignored batch " + std::to_string(r.batch) + " of " + r.experiment.str() + " from " +
          r.learner_id + " attempt " + std::to_string(r.attempt) +
          (row && row.value() ? " (assigned: " + row.value()->learner_id + " attempt " +
                                    std::to_string(row.value()->attempts) + ")"
                              : " (no such experiment)"));
      continue;
    }
    auto stored = db_->store_batch(r.experiment.str(), r.batch, r.report_json, r.policy_json,
                                   r.policy_version, r.warm_start_json);
    if (!stored) {
      log("cannot store batch " + std::to_string(r.batch) + " of " + r.experiment.str() + ": " +
          stored.error());
      continue;
    }
    metrics_->record_sample("BatchReport", stored.value() ? "accepted" : "duplicate");
    to_ack.insert(r.experiment.str());
  }
  for (const std::string& id : to_ack) publish_ack(id);
}

void Bridge::read_evaluations() {
  std::vector<wire::Evaluation> got;
  (void)evaluations_.take([&](const activesense_msg_Evaluation& m) {
    auto e = wire::decode_evaluation(m);
    if (!e) {
      metrics_->record_sample("Evaluation", "refused");
      return;
    }
    got.push_back(std::move(e.value()));
  });
  for (const wire::Evaluation& e : got) {
    auto row = db_->experiment(e.experiment.str());
    if (!row || !row.value() || row.value()->learner_id != e.learner_id ||
        row.value()->attempts != e.attempt) {
      metrics_->record_sample("Evaluation", "ignored");
      continue;
    }
    auto stored = db_->store_evaluation(e.experiment.str(), e.results_json);
    if (!stored) {
      log("cannot store the evaluation of " + e.experiment.str() + ": " + stored.error());
      continue;
    }
    metrics_->record_sample("Evaluation", stored.value() ? "accepted" : "duplicate");
    publish_ack(e.experiment.str());
  }
}

void Bridge::plan() {
  std::set<std::string> changed;
  {
    std::lock_guard lock(mutex_);
    changed.swap(changed_);
  }
  auto rows = db_->unfinished();
  if (!rows) {
    log("cannot read experiments: " + rows.error());
    return;
  }
  std::vector<Placement> placements;
  for (const ExperimentRow& r : rows.value())
    placements.push_back({r.id, r.state, r.learner_id, r.attempts, r.max_attempts});
  std::map<std::string, double> learners;
  {
    std::lock_guard lock(mutex_);
    for (const auto& [id, s] : seen_)
      if (s.role == wire::Role::kLearner) learners[id] = s.last_seen_s;
  }
  const Clockwork clock{now_s(), 0.0, options_.learner_timeout_s};
  for (const Decision& d : plan_assignments(placements, learners, clock)) {
    Result<ChangeOutcome> r = ChangeOutcome::kDone;
    switch (d.kind) {
      case Decision::Kind::kAssign:
        r = db_->assign(d.experiment_id, d.learner_id, d.expected_attempts);
        break;
      case Decision::Kind::kRequeue:
        r = db_->requeue(d.experiment_id, d.expected_attempts);
        break;
      case Decision::Kind::kFail:
        r = db_->fail(d.experiment_id, d.reason);
        if (r && r.value() == ChangeOutcome::kDone) log(d.experiment_id + " FAILED: " + d.reason);
        break;
    }
    if (!r) log("cannot update " + d.experiment_id + ": " + r.error());
    changed.insert(d.experiment_id);
  }
  // Publish every claim that changed (and those the HTTP side named: stopped ones included).
  for (const std::string& id : changed) {
    auto row = db_->experiment(id);
    if (!row || !row.value()) {
      published_.erase(id);
      continue;
    }
    publish_experiment(*row.value());
  }
}

void Bridge::publish_experiment(const ExperimentRow& row) {
  // A finished experiment's learner is told to stop; SUCCEEDED needs no word (the learner ended
  // it), but STOPPED and FAILED (by the API, e.g. silence) must reach a learner still running it.
  if (row.state == wire::ExperimentState::kSucceeded) return;
  // Never assigned: there is nobody to tell anything yet.
  if (row.attempts == 0) return;
  const std::string key = claim_key(row);
  auto it = published_.find(row.id);
  if (it != published_.end() && it->second == key) return;
  auto id = wire::ExperimentId::parse(row.id);
  if (!id) return;
  auto warm = db_->initial_warm_start(row.id);
  if (!warm) {
    log("cannot read the warm start of " + row.id + ": " + warm.error());
    return;
  }
  wire::Experiment e{
      id.value(),
      row.config_json,
      warm.value(),
      row.learner_id,
      static_cast<std::int32_t>(std::max<std::int64_t>(1, row.attempts)),
      row.state == wire::ExperimentState::kRunning || row.state == wire::ExperimentState::kPending
          ? wire::ExperimentState::kRunning
          : wire::ExperimentState::kStopped};
  // PENDING: nobody is to run it (an earlier learner, if any, ends its run).
  if (row.state == wire::ExperimentState::kPending) e.learner_id.clear();
  const activesense_msg_Experiment m = to_message(e);
  if (Status s = experiments_.write(m); !s) {
    log("cannot publish " + row.id + ": " + s.error());
    return;
  }
  published_[row.id] = key;
}

void Bridge::publish_ack(const std::string& id) {
  auto parsed = wire::ExperimentId::parse(id);
  if (!parsed) return;
  auto n = db_->batches_stored(id);
  auto eval = db_->evaluation(id);
  if (!n || !eval) return;
  wire::Ack a{parsed.value(), static_cast<std::int32_t>(n.value()), eval.value().has_value()};
  const activesense_msg_Ack m = to_message(a);
  if (Status s = acks_.write(m); !s) log("cannot publish the ack of " + id + ": " + s.error());
}

void Bridge::republish_all() {
  std::int64_t after = 0;
  for (;;) {
    auto rows = db_->experiments(std::nullopt, after, 500);
    if (!rows) {
      log("cannot read experiments: " + rows.error());
      return;
    }
    if (rows->empty()) break;
    for (const ExperimentRow& r : rows.value()) {
      if (!wire::is_final(r.state)) publish_experiment(r);
      publish_ack(r.id);
      after = r.seq;
    }
  }
}

nlohmann::json Bridge::workers_json() const {
  const double now = now_s();
  nlohmann::json out = nlohmann::json::array();
  std::lock_guard lock(mutex_);
  for (const auto& [id, s] : seen_) {
    const double timeout =
        s.role == wire::Role::kLearner ? options_.learner_timeout_s : options_.worker_timeout_s;
    out.push_back({{"process_id", id},
                   {"role", s.role == wire::Role::kLearner ? "learner" : "worker"},
                   {"live", now - s.last_seen_s <= timeout},
                   {"last_heartbeat", s.last_seen_at},
                   {"seconds_since_heartbeat", now - s.last_seen_s},
                   {"episodes_done", s.episodes_done},
                   {"episodes_per_s", s.episodes_per_s}});
  }
  return out;
}

std::vector<Gauge> Bridge::gauges() const {
  const double now = now_s();
  Gauge live{
      "activesense_processes_live", "Processes heartbeating within their timeout, by role.", {}};
  double learners = 0, workers = 0;
  {
    std::lock_guard lock(mutex_);
    for (const auto& [id, s] : seen_) {
      const bool learner = s.role == wire::Role::kLearner;
      const double timeout = learner ? options_.learner_timeout_s : options_.worker_timeout_s;
      if (now - s.last_seen_s <= timeout) (learner ? learners : workers) += 1;
    }
  }
  live.samples = {{"role=\"learner\"", learners}, {"role=\"worker\"", workers}};
  return {live};
}

}  // namespace activesense::api
