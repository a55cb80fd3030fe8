// Every DDS message the learner builds or reads, in one place, through the wire contract
// (common/wire): policies, statuses, batch reports, evaluations, work orders and heartbeats out;
// experiments, acknowledgements and heartbeats in. Episodes come in through the inbox and are
// decoded by the ingest.
#include <algorithm>
#include <nlohmann/json.hpp>
#include <sstream>

#include "learner.hpp"

namespace activesense::learner {

void Learner::publish_policy(ExperimentRun& r) {
  const Trainer& t = r.trainer();
  const auto version = t.policy_version();
  wire::Policy p{r.stored.id, version, std::nullopt};
  if (version > 0) p.linear = LinearPolicyData{t.basis(), t.weights(), r.config().training.epsilon};
  wire::PolicyScratch scratch;
  if (Status s = policies_out_.write(wire::to_message(p, scratch)); !s) log(s.error());
}

void Learner::publish_status(const StoredExperiment& e, const ExperimentRun* run,
                             const std::string& error_override, bool to_file) {
  if (e.released) return;  // another learner's: nothing more from this one
  const std::string& id = e.id.str();
  const std::string state(wire::state_name(e.state));
  const std::string& error = error_override.empty() ? e.error : error_override;
  wire::ExperimentStatus m{e.id,
                           e.state,
                           run ? run->trainer().next_batch() : 0,
                           run ? run->config().training.max_batches : 0,
                           run ? run->trainer().policy_version() : 0,
                           run ? run->episodes_stored() : 0,
                           e.rejected,
                           error,
                           options_.learner_id,
                           e.attempt,
                           wire::is_final(e.state) ? wire::Phase::kDone : wire::Phase::kTraining};
  if (run && m.phase == wire::Phase::kTraining) {
    m.phase_episodes_total = static_cast<std::uint64_t>(run->config().training.max_batches) *
                             static_cast<std::uint64_t>(run->trainer().episodes_per_batch());
    m.phase_episodes_done = std::min(m.episodes_stored, m.phase_episodes_total);
  }
  m.unordered_samples = run ? run->unordered : 0;
  if (run && run->evaluation && !wire::is_final(e.state)) {  // after training: its phases
    m.phase = run->evaluation->phase();
    m.phase_episodes_done = run->evaluation->episodes_done();
    m.phase_episodes_total = run->evaluation->episodes_total();
  }
  if (Status s = status_out_.write(wire::to_message(m)); !s) log(s.error());
  if (!to_file) return;
  // The same as a file for operators and tests.
  const nlohmann::json j = {{"experiment", id},
                            {"state", state},
                            {"error", error},
                            {"batches_done", m.batches_done},
                            {"batches_total", m.batches_total},
                            {"policy_version", m.policy_version},
                            {"episodes_stored", m.episodes_stored},
                            {"phase", wire::phase_name(m.phase)},
                            {"phase_episodes_done", m.phase_episodes_done},
                            {"phase_episodes_total", m.phase_episodes_total},
                            {"rejected_samples", m.rejected_samples},
                            {"unordered_samples", m.unordered_samples},
                            {"rejected_unknown_experiment", rejected_unknown_},
                            {"refused_submissions", refused_submissions_},
                            // Since the start, this learner's (not this experiment's): the costs
                            // per stage of "Speed and scale" in the README.
                            {"learner_cpu_s",
                             {{"process", cpu_seconds(CLOCK_PROCESS_CPUTIME_ID)},
                              {"main_thread", cpu_seconds(CLOCK_THREAD_CPUTIME_ID)},
                              {"store", stage_cpu_.store_s},
                              {"commit", stage_cpu_.commit_s},
                              {"batch", stage_cpu_.batch_s},
                              {"batch_main_thread", stage_cpu_.batch_main_thread_s}}}};
  const auto dir = experiment_dir(e.id);
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (Status s = write_text(dir / "status.json", j.dump(2)); !s) log(s.error());
}

void Learner::publish_refusal(const std::string& id_text, const std::string& error) {
  // On DDS only, under the id as it came: it names no file and no row.
  const wire::Refusal refusal{id_text, error};
  const auto m = wire::to_message(refusal);
  if (!m) return log("a refused submission's id is too long to answer under");
  if (Status s = status_out_.write(*m); !s) log(s.error());
}

void Learner::publish_report(const StoredExperiment& e, const StoredReport& r) {
  if (e.released) return;
  const wire::BatchReport m{e.id,      r.batch,       r.report_json,    options_.learner_id,
                            e.attempt, r.policy_json, r.warm_start_json};
  if (Status s = reports_out_.write(wire::to_message(m)); !s) log(s.error());
}

void Learner::publish_evaluation_message(const StoredExperiment& e,
                                         const std::string& results_json) {
  if (e.released) return;
  const wire::Evaluation m{e.id, options_.learner_id, e.attempt, results_json};
  if (Status s = evaluations_out_.write(wire::to_message(m)); !s) log(s.error());
}

void Learner::republish(Clock::time_point now) {
  if (deliveries_.empty() ||
      now - last_republish_ < std::chrono::duration<double>(options_.republish_interval_s))
    return;
  last_republish_ = now;
  for (const auto& [id, d] : deliveries_) {
    const auto a = acks_.find(id);
    const int from = a == acks_.end() ? 0 : a->second.batches_stored;
    StoredExperiment claim{d.id, "", "",        wire::ExperimentState::kRunning,
                           "",   0,  d.attempt, options_.learner_id,
                           false};
    if (from < d.reports) {
      auto reports = store_->batch_reports(d.id, from);
      if (!reports) {
        log("experiment '" + id + "': cannot read its reports to republish: " + reports.error());
        continue;
      }
      for (const StoredReport& r : reports.value())
        if (!r.policy_json.empty()) publish_report(claim, r);  // a schema-4 row has none
    }
    if (d.evaluation && (a == acks_.end() || !a->second.evaluation_stored)) {
      auto results = store_->evaluation(d.id);
      if (results && results->has_value()) publish_evaluation_message(claim, **results);
    }
  }
}

void Learner::take_acks() {
  acks_in_.take([&](const activesense_msg_Ack& m) {
    auto a = wire::decode_ack(m);
    if (!a) return log("ignored an acknowledgement: " + a.error());
    // The API is the system of record: its latest word holds, also when it says less than before
    // (a database restored from a backup gets everything again).
    acks_.insert_or_assign(a->experiment.str(), a.value());
  });
}

bool Learner::send_order(const ExperimentRun& r, const LeaseScheduler::Order& o,
                         const std::string& task_json) {
  const dds::Writer<activesense_msg_WorkOrder>* out = order_writer(o.worker);
  if (!out) return false;
  const wire::WorkOrder m{r.stored.id,          o.worker,  o.order_id, r.trainer().policy_version(),
                          r.stored.config_json, o.indices, task_json};
  if (Status s = out->write(wire::to_message(m)); !s) {
    log(s.error());
    return false;
  }
  return true;
}

void Learner::take_experiments() {
  experiments_in_.take([&](const activesense_msg_Experiment& m) {
    auto e = wire::decode_experiment(m);
    if (e) return claimed(e.value());
    // Refused as submitted_over_dds refuses a bad id: counted, logged, answered under the id sent.
    ++refused_submissions_;
    log("refused a submission: " + e.error());
    publish_refusal(wire::id_as_sent(m), std::string(error_kind_name(e.kind())) + ": " + e.error());
  });
}

void Learner::take_heartbeats(Clock::time_point now) {
  // Each worker's beats come through a reader of its partition alone (service::WorkerBeats), so
  // no other identity can displace them.
  const Status opened =
      heartbeats_in_->take([&](const activesense_msg_Heartbeat& m, const std::string& sender) {
        auto h = wire::decode_heartbeat(m);
        if (!h) return;
        // Only the worker whose partition it came in is heard from: one worker cannot keep another
        // alive (or make a phantom one) to draw orders.
        if (h->role == wire::Role::kWorker && h->process_id == sender)
          return scheduler_.heard_from(h->process_id, now);
        // Logged once per (sender, claim): heartbeats repeat several times a second.
        const std::string claim = sender + "\n" + h->process_id;
        if (refused_heartbeats_.size() < kMaxRefusedHeartbeats &&
            refused_heartbeats_.insert(claim).second)
          log("refused heartbeats of '" + h->process_id + "' (role " +
              (h->role == wire::Role::kWorker ? "worker" : "learner") + ") sent by " +
              (sender.empty() ? std::string("a writer in no worker's partition")
                              : "worker '" + sender + "'") +
              " (logged once)");
      });
  if (!opened) log_sample(opened.error());
}

const dds::Writer<activesense_msg_WorkOrder>* Learner::order_writer(const std::string& worker) {
  auto it = orders_out_.find(worker);
  if (it == orders_out_.end()) {
    auto w =
        dds::open_writer<activesense_msg_WorkOrder>(*participant_, wire::worker_partition(worker));
    if (!w) {
      log("worker '" + worker + "': " + w.error());
      return nullptr;
    }
    it = orders_out_.emplace(worker, std::move(w.value())).first;
  }
  // Orders are volatile: one written before the worker's reader is matched would never arrive.
  return it->second.matched_readers() > 0 ? &it->second : nullptr;
}

void Learner::drop_silent_order_writers(Clock::time_point now) {
  // A silent worker's order writer goes; it is made again if the worker comes back.
  for (auto it = orders_out_.begin(); it != orders_out_.end();)
    if (!scheduler_.alive(it->first, now)) {
      std::ostringstream m;
      m << "worker '" << it->first << "' fell silent (no heartbeat for "
        << options_.worker_timeout_s << " s): no orders until it beats again";
      log(m.str());
      it = orders_out_.erase(it);
    } else
      ++it;
}

}  // namespace activesense::learner
