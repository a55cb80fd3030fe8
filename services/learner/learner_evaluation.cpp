// The learner's side of an experiment's phases after training: it starts them after the last
// batch (or finds them in the evaluation store after a restart), routes evaluation episodes
// (task >= 1) to them, writes what arrived, hands the open episodes of the current phase out as
// evaluation orders under the same lease scheduler as training, and at the end publishes the
// results and records SUCCEEDED. The phases themselves are evaluation_phase's.
#include "learner.hpp"

namespace activesense::learner {

bool Learner::start_evaluation(ExperimentRun& r) {
  if (!r.config().evaluation.enabled) return false;
  if (r.evaluation) return true;
  scheduler_.release_all(r.leases);
  auto phase = with_retries([&] {
    return EvaluationPhase::start(r.stored.id, r.config(), r.trainer().policy_version(),
                                  *evaluation_store_);
  });
  if (!phase) {
    fail_run(r, "evaluation: " + phase.error());
    return true;
  }
  r.evaluation = std::move(phase.value());
  r.reported_in_batch = r.evaluation->episodes_done();
  log("experiment '" + r.stored.id.str() + "': phase " +
      std::string(wire::phase_name(r.evaluation->phase())) + ", " +
      std::to_string(r.evaluation->episodes_done()) + " of " +
      std::to_string(r.evaluation->episodes_total()) + " episodes stored");
  publish_status(r);
  return true;
}

Status Learner::evaluation_arrival(ExperimentRun& r, const wire::EpisodeFacts& m) {
  if (!r.running()) return ok_status();  // late arrivals after the end change nothing
  std::string why;
  auto verdict = EvaluationPhase::Verdict::kReject;
  if (r.evaluation)
    verdict = r.evaluation->check(m.task, m.episode_index, m.seed, m.policy_version, why);
  else
    why = "an episode of evaluation task " + std::to_string(m.task) + " during training";
  switch (verdict) {
    case EvaluationPhase::Verdict::kIgnore:
      return ok_status();
    case EvaluationPhase::Verdict::kReject:
      if (Status s = reject(&r, why); !s) {
        r.uncommitted = true;
        return s;
      }
      return ok_status();
    case EvaluationPhase::Verdict::kStore:
      break;
  }
  // Whatever task and index a worker claims, an evaluation order of this phase must have asked
  // that worker for it: another experiment's participant cannot fill this one's tables.
  if (r.require_orders && !r.evaluation->ordered_from(m.task, m.episode_index, m.worker_id)) {
    ++r.unordered;
    log_sample("experiment '" + r.stored.id.str() + "': not stored (late or unordered): episode " +
               std::to_string(m.episode_index) + " of evaluation task " + std::to_string(m.task) +
               " from worker '" + std::string(m.worker_id) +
               "': no order of this learner asked for it");
    return ok_status();
  }
  EvaluationEpisode e;
  e.task = m.task;
  e.index = m.episode_index;
  e.worker_id = std::string(m.worker_id);
  // The facts are all an evaluation keeps (the decoder checked the outcome code).
  e.facts.seed = m.seed;
  e.facts.outcome = static_cast<Outcome>(m.outcome);
  e.facts.miss_distance_cm = m.miss_distance_cm;
  e.facts.total_return = m.total_return;
  e.facts.duration_s = m.duration_s;
  scheduler_.end_lease(r.evaluation->leases, r.evaluation->arrived(std::move(e)));
  return ok_status();
}

void Learner::step_evaluation(ExperimentRun& r, Clock::time_point now, bool progress_due) {
  EvaluationPhase& p = *r.evaluation;
  if (p.has_pending()) {
    if (Status s = p.flush(*evaluation_store_); !s) {
      store_failed(r, s.error(), now);  // the episodes are open again; orders back off
      if (!r.running()) return;
    } else {
      r.store_failures = 0;
    }
  }
  auto moved = p.advance(*evaluation_store_);
  if (!moved) {
    if (moved.kind() == ErrorKind::kUnavailable) return store_failed(r, moved.error(), now);
    return fail_run(r, "evaluation: " + moved.error());
  }
  if (moved.value()) {
    scheduler_.release_all(p.leases);  // the old phase's slots
    r.reported_in_batch = p.episodes_done();
    log("experiment '" + r.stored.id.str() + "': phase " +
        std::string(wire::phase_name(p.phase())));
    if (p.phase() == wire::Phase::kDone) return finish_evaluation(r);
    publish_status(r);
  }
  if (now >= r.orders_wait_until) assign_evaluation_work(r, now);
  // Progress, as in training: committed counts, rejections included.
  const std::uint64_t rejected = r.stored.rejected + rejected_unknown_ + r.unordered;
  if (progress_due &&
      (p.episodes_done() != r.reported_in_batch || rejected != r.reported_rejected)) {
    r.reported_in_batch = p.episodes_done();
    r.reported_rejected = rejected;
    publish_status(r);
  }
}

void Learner::assign_evaluation_work(ExperimentRun& r, Clock::time_point now) {
  EvaluationPhase& p = *r.evaluation;
  scheduler_.expire(p.leases, now);
  const auto reachable = [this](const std::string& w) { return order_writer(w) != nullptr; };
  const auto taken = [&p](std::uint64_t slot) { return p.slot_taken(slot); };
  for (const auto& t : p.open_tasks()) {
    const auto orders =
        scheduler_.plan(p.leases, t.scan_from_slot, t.end_slot, taken, now, reachable);
    if (orders.empty()) continue;
    const std::string task_json = task_to_json(t.task->task);
    for (const auto& o : orders) {
      LeaseScheduler::Order episodes = o;  // the task's own episode numbers
      for (auto& i : episodes.indices) i -= t.first_slot;
      if (send_order(r, episodes, task_json)) {
        scheduler_.sent(p.leases, o, now);
        p.ordered(o);
      }
    }
  }
}

void Learner::finish_evaluation(ExperimentRun& r) {
  auto results = with_retries([&] { return r.evaluation->results_json(*evaluation_store_); });
  if (!results) return fail_run(r, "evaluation results: " + results.error());
  const std::string text = results->dump();
  if (text.size() > wire::kMaxResultsBytes)
    return fail_run(r, "evaluation results: " + std::to_string(text.size()) +
                           " bytes, more than the " + std::to_string(wire::kMaxResultsBytes) +
                           " an Evaluation may carry");
  const auto dir = experiment_dir(r.stored.id);
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (Status s = write_text(dir / "evaluation.json", results->dump(2)); !s)
    return fail_run(r, s.error());
  if (Status s = publish_evaluation(r, text); !s) return fail_run(r, s.error());
  record_succeeded(r);
}

}  // namespace activesense::learner
