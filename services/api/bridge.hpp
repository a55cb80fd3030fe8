// The API's side of DDS: publishes each experiment's claim (Experiment: the learner assigned, the
// attempt, RUNNING or STOPPED) and what the database holds of it (Ack), reads Heartbeat,
// ExperimentStatus, BatchReport and Evaluation, and writes what it accepts to the results
// database. It carries out the assignment room's decisions (assignment.hpp) on a steady clock.
//
// Design decisions:
// - Only the assigned (learner_id, attempt) is heard: a status, report or evaluation of any other
//   learner or attempt is counted (metrics: ignored) and dropped. A report of the attempt that
//   finished an experiment is still stored (it republishes until acknowledged).
// - Batches, their policy (version batch + 1) and the final warm start are stored INSERT OR IGNORE
//   in one transaction, so a batch recomputed by a later attempt or republished after an API
//   restart lands once; the Ack that follows says how many are stored without a gap.
// - A finished state never changes (results_db guards every update).
// - After a restart everything is republished from the database: each unfinished experiment's
//   claim and every experiment's Ack; the learners republish what is not acknowledged.
// - Heartbeats update an in-memory table (GET /workers, liveness); the processes table is written
//   at most every few seconds per process, not on every heartbeat.
// Thread safety: run() on one thread; notify(), workers_json() and gauges() from any thread.
#pragma once

#include <atomic>
#include <chrono>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>

#include "dds/dds.hpp"
#include "log_repeats.hpp"
#include "metrics.hpp"
#include "results_db.hpp"
#include "status/result.hpp"
#include "wire/messages.hpp"
#include "wire/topics.hpp"
#include "worker_beats.hpp"

namespace activesense::api {

struct BridgeOptions {
  dds::DomainOptions domain;
  double learner_timeout_s = 5;
  double worker_timeout_s = 5;
  double tick_s = 0.25;  // how often assignments are planned
};

class Bridge {
 public:
  static Result<std::unique_ptr<Bridge>> create(BridgeOptions o, ResultsDb& db, Metrics& m);
  ~Bridge();
  // Until `stop`; errors of the database are logged and retried, never fatal.
  void run(const std::atomic<bool>& stop);
  // An experiment's wanted state changed (submitted, stopped, deleted): plan and publish soon.
  void notify(const std::string& id);
  nlohmann::json workers_json() const;
  std::vector<Gauge> gauges() const;

 private:
  Bridge() = default;
  using Clock = std::chrono::steady_clock;
  double now_s() const;
  void read_heartbeats();
  void read_statuses();
  void read_reports();
  void read_evaluations();
  void plan();
  void publish_experiment(const ExperimentRow& row);
  void publish_ack(const std::string& id);
  void republish_all();

  BridgeOptions options_;
  ResultsDb* db_ = nullptr;
  Metrics* metrics_ = nullptr;
  Clock::time_point started_;
  std::unique_ptr<dds::Participant> participant_;
  dds::Writer<activesense_msg_Experiment> experiments_;
  dds::Writer<activesense_msg_Ack> acks_;
  dds::Reader<activesense_msg_Heartbeat> learner_beats_;  // wire::kLearnerPartition
  std::optional<service::WorkerBeats> worker_beats_;      // wire::kWorkerPartitions, per worker
  service::LogRepeats log_repeats_;                       // worker_beats_' failures
  dds::Reader<activesense_msg_ExperimentStatus> statuses_;
  dds::Reader<activesense_msg_BatchReport> reports_;
  dds::Reader<activesense_msg_Evaluation> evaluations_;
  std::unique_ptr<dds::GuardCondition> wake_;
  std::unique_ptr<dds::WaitSet> waitset_;

  struct Seen {
    wire::Role role = wire::Role::kWorker;
    double first_seen_s = 0, last_seen_s = 0, last_recorded_s = -1e9;
    std::string first_seen_at, last_seen_at;
    std::uint64_t sequence_number = 0, episodes_done = 0;
    // For episodes/s: the count and time of a heartbeat about a second back.
    std::uint64_t rate_episodes = 0;
    double rate_from_s = 0, episodes_per_s = 0;
  };
  mutable std::mutex mutex_;  // guards seen_ and changed_
  std::map<std::string, Seen> seen_;
  std::set<std::string> changed_;
  // Refused heartbeat claims already logged (sender, id, role), up to a bound.
  static constexpr std::size_t kMaxRefusedLogged = 1024;
  std::set<std::string> refused_;
  // What was last published per experiment (learner, attempt, state), so unchanged claims are
  // not written again each tick.
  std::map<std::string, std::string> published_;
};

}  // namespace activesense::api
