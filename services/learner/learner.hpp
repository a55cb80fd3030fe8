// activesense-learner: claims experiments that arrive on DDS, hands out episode indices to the live
// workers under leases, validates and stores every episode (once), and after each complete batch
// runs the paper's protocol step (common/training) over the stored episodes in index order, then
// publishes the next policy, a batch report and the status. Restarted, it rebuilds every
// experiment from its store by replaying the stored batches, so it ends with the same weights.
//
// The learner's rooms: inbox (the receive thread's hand-off), lease_scheduler (who runs what,
// until when), experiment_run (one experiment's batch accounting and protocol step), submission
// (what was asked, and when two asks agree), store (SQLite and the payload file),
// learner_ingest.cpp (arrivals into store transactions, and what a lost one undoes),
// learner_messages.cpp (the one place where DDS messages are built and read), and learner.cpp:
// start-up, accepting experiments, batches, orders, and the loop.
//
// Decisions:
// - States are wire::ExperimentState; an accepted experiment is RUNNING at once (the learner has
//   no queue), SUCCEEDED after its last batch (with evaluation.enabled, after its tuning and
//   evaluation phases: learner_evaluation.cpp, evaluation_phase, evaluation_store), FAILED with
//   the reason in `error`. Statuses carry
//   state_name(state) in their string field.
// - Memory follows the store. Episodes are counted when added to the open transaction; when a
//   payload write or a commit fails, the store rolls the whole transaction back and every run
//   with episodes in it reloads its batch accounting from the store, so those episodes are open
//   again and re-issued. A run touched by kStoreAttempts failed store calls in a row ends
//   FAILED with the store's message; between failures its orders wait (back-off doubling from
//   kStoreBackoff). Calls that cannot wait for the next loop (a batch report, a state, a new
//   experiment, the replay at a restart) are retried at once the same number of times when the
//   store failed (ErrorKind::kUnavailable), never for bad input.
// - A re-submitted id with the same configuration and warm start (equal as JSON) is idempotent.
//   With another one it is refused as a conflict: logged, counted, the first experiment left as
//   it is, and the refusal answered on the status topic with the first experiment's status as it
//   stands whose error field reads "conflict: ..." (the IDL has no other place for it; the
//   experiment's next status carries its own error again). An id that is not a valid
//   wire::ExperimentId is refused the same way (FAILED, "invalid argument: ..."), on DDS only:
//   it never becomes a path or a row.
// - Claims (the API assigns experiments; see wire/messages.hpp): the learner runs an Experiment
//   only when it says RUNNING and names this learner or kAnyLearner ("*", the direct mode of
//   submit-dds and --experiment files: one learner per domain). A sample of the same or a later
//   attempt naming another learner (or none) releases it: the run ends at once and silently (no
//   status, no report, no republishing; late episodes are ignored), and the store marks it
//   released, so a restart does not resume it. STOPPED ends the run as STOPPED (final, with its
//   status). A later attempt naming this learner again resumes from the store (its episodes and
//   batches hold whatever the attempt: results never depend on who computed them), or, when the
//   experiment had ended, republishes its results under the new attempt. Older attempts are
//   stale samples and change nothing.
// - Republishing: every batch report is stored with the policy learned after it and, on the last
//   batch, the warm start; an evaluation is stored by publish_evaluation. For experiments claimed
//   by name (never "*": no API acknowledges the direct mode), everything the latest Ack does not
//   cover is republished every republish_interval_s, also by a restarted learner from its store,
//   until acknowledged or released. --exit-when-done waits for those acknowledgements too.
#pragma once

#include <time.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "dds/dds.hpp"
#include "experiment_run.hpp"
#include "inbox.hpp"
#include "lease_scheduler.hpp"
#include "log_repeats.hpp"
#include "store.hpp"
#include "submission.hpp"
#include "wire/messages.hpp"
#include "wire/topics.hpp"
#include "worker_beats.hpp"

namespace activesense::learner {

// CPU seconds of this thread or process (CLOCK_THREAD_CPUTIME_ID, CLOCK_PROCESS_CPUTIME_ID).
inline double cpu_seconds(clockid_t clock) {
  timespec t{};
  ::clock_gettime(clock, &t);
  return static_cast<double>(t.tv_sec) + static_cast<double>(t.tv_nsec) * 1e-9;
}

struct Options {
  dds::DomainOptions domain;
  std::string state_dir = "learner-state";
  std::string learner_id = "learner";
  double worker_timeout_s = 3.0;  // a worker silent this long is gone; its leases are re-issued
  double lease_s = 60.0;          // an order not finished within this is re-issued
  int episodes_per_order = 2;
  double status_interval_s = 0.5;  // progress statuses inside a batch at most this often
  int solver_threads = 1;
  std::vector<std::string> experiment_files;  // submitted at start, as if by submit-dds
  double republish_interval_s = 2.0;          // unacknowledged reports and evaluations, this often
  // A training episode is stored only if an order of this learner asked its worker for its index
  // under its policy version (ExperimentRun::check); false for benchmarks that publish without.
  bool require_orders = true;
};

// What of an experiment claimed by name the learner holds for the API: its stored reports and
// evaluation, republished until an Ack covers them.
struct Delivery {
  wire::ExperimentId id;
  std::int32_t attempt = 1;
  int reports = 0;          // batch reports stored (batches 0 .. reports - 1)
  bool evaluation = false;  // an evaluation is stored
};

class Learner {
 public:
  static Result<std::unique_ptr<Learner>> create(const Options& options);
  // Runs until `stop` is set (SIGTERM) or, with exit_when_done, until every experiment ended.
  Status run(const std::atomic<bool>& stop, bool exit_when_done);

  static constexpr int kStoreAttempts = 5;
  static constexpr auto kStoreBackoff = std::chrono::milliseconds(100);

 private:
  using Clock = std::chrono::steady_clock;
  explicit Learner(Options o);

  // Submissions and claims (learner.cpp).
  Status accept(const Submission& s);
  // An Experiment sample: run it, stop it, or let it go (see the claims in the header).
  void claimed(const wire::Experiment& e);
  void release(const wire::Experiment& e);
  void stop_run(const wire::Experiment& e);
  // Ends every lease of the run (training's, and any phase's after it).
  void end_leases(ExperimentRun& r);
  // A later attempt of a claim this learner holds: stored, and its results go out under it.
  Status adopt_attempt(StoredExperiment& e, const Submission& s);
  Status start_run(const StoredExperiment& stored, bool replay);
  // Keeps (or forgets) what of e is republished until acknowledged.
  void track(const StoredExperiment& e);
  bool delivered(const Delivery& d) const;

  // Ingest (learner_ingest.cpp): arrivals into the store's open transaction, and what a failed
  // one undoes.
  void store_arrivals(Clock::time_point now, bool timed_out);
  // m's arrays must stay valid until the store's next write_payload() (they are stored in place).
  // An error is the store's: the caller abandons the transaction.
  // `decoded` is wire::decode_episode(m), made by the inbox, `sender` the worker whose partition
  // it came in (Inbox::Arrival::sender): a sample naming another worker is refused.
  Status handle_episode(const activesense_msg_EpisodeResult& m,
                        const Result<wire::EpisodeView>& decoded, const std::string& sender,
                        Clock::time_point now);
  Status reject(ExperimentRun* run, const std::string& why);
  void commit(Clock::time_point now);
  void abandon_transaction(const std::string& error, Clock::time_point now);
  // A failed store call that touched this run: back off, or after kStoreAttempts fail the run.
  void store_failed(ExperimentRun& run, const std::string& error, Clock::time_point now);
  template <class Write>
  auto with_retries(Write write) -> decltype(write());

  // Batches and orders.
  void complete_batch(ExperimentRun& run, Clock::time_point now);
  // The experiment's last batch is learned: writes its result files, then starts the evaluation
  // phases or records SUCCEEDED (or fails the run if any of that cannot be written).
  void record_end(ExperimentRun& r);
  void record_succeeded(ExperimentRun& r);
  void assign_work(ExperimentRun& run, Clock::time_point now);
  void fail_run(ExperimentRun& run, const std::string& error);
  // Stores and publishes an experiment's evaluation (results_json: a JSON object, the evaluation
  // room's format), then republishes it until acknowledged. For the evaluation phase: an error
  // is the store's (after retries); the caller fails the run.
  Status publish_evaluation(ExperimentRun& run, const std::string& results_json);
  // STATE_DIR/experiments/ID: only ever of a wire::ExperimentId.
  std::filesystem::path experiment_dir(const wire::ExperimentId& id) const;
  static Status write_text(const std::filesystem::path& p, const std::string& text);
  static void log(const std::string& m);
  // Logs what a sender can repeat at will (a rejected or unordered sample): the 1st, 10th, 100th,
  // ... time of each message (its numbers aside), with its count (service::LogRepeats), so a flood
  // cannot fill stderr.
  void log_sample(const std::string& m);

  // Phases after training (learner_evaluation.cpp). False when the experiment has none.
  bool start_evaluation(ExperimentRun& r);
  // An episode of an evaluation task (task >= 1), decoded; an error is the store's.
  Status evaluation_arrival(ExperimentRun& r, const wire::EpisodeFacts& m);
  void step_evaluation(ExperimentRun& r, Clock::time_point now, bool progress_due);
  void assign_evaluation_work(ExperimentRun& r, Clock::time_point now);
  void finish_evaluation(ExperimentRun& r);

  // Messages (learner_messages.cpp): the only code that builds or reads DDS messages.
  void publish_policy(ExperimentRun& run);
  // The status on DDS and as STATE_DIR/experiments/ID/status.json.
  void publish_status(const ExperimentRun& run) { publish_status(run.stored, &run, "", true); }
  // `error` (when not empty) instead of the stored one; the file only when to_file (an answer
  // to a refused submission leaves the experiment's file as it is).
  void publish_status(const StoredExperiment& e, const ExperimentRun* run, const std::string& error,
                      bool to_file);
  void publish_refusal(const std::string& id_text, const std::string& error);
  void publish_report(const StoredExperiment& claim, const StoredReport& report);
  void publish_evaluation_message(const StoredExperiment& claim, const std::string& results_json);
  // Everything of the deliveries the acknowledgements do not cover, when due.
  void republish(Clock::time_point now);
  void take_acks();
  // task_json: empty for training episodes, else the evaluation task the episodes belong to.
  bool send_order(const ExperimentRun& run, const LeaseScheduler::Order& order,
                  const std::string& task_json = {});
  void take_experiments();
  void take_heartbeats(Clock::time_point now);
  // The worker's order writer (made on first use), or null until its reader is matched.
  const dds::Writer<activesense_msg_WorkOrder>* order_writer(const std::string& worker);
  void drop_silent_order_writers(Clock::time_point now);

  // The longest an arrived episode waits in an open store transaction (and so in statuses).
  static constexpr auto kCommitEvery = std::chrono::milliseconds(5);
  static constexpr double kHeartbeatInterval_s = 0.5;

  Options options_;
  std::unique_ptr<Store> store_;
  std::unique_ptr<EvaluationStore> evaluation_store_;
  std::unique_ptr<dds::Participant> participant_;
  Inbox inbox_;                   // before the reader whose listener fills it
  dds::GuardCondition arrivals_;  // raised when the inbox turns non-empty
  dds::Reader<activesense_msg_Experiment> experiments_in_;
  dds::Reader<activesense_msg_EpisodeResult> episodes_in_;
  std::optional<service::WorkerBeats> heartbeats_in_;  // made with the participant
  service::LogRepeats sample_log_;                     // log_sample's counts
  // Episodes Cyclone deserialised (not read in place) when last logged: logged at 1, 2, 4, ...
  std::size_t deserialised_logged_ = 0;
  dds::Reader<activesense_msg_Ack> acks_in_;
  // One writer per live worker, in that worker's order partition (wire::worker_partition).
  std::map<std::string, dds::Writer<activesense_msg_WorkOrder>> orders_out_;
  dds::Writer<activesense_msg_Policy> policies_out_;
  dds::Writer<activesense_msg_BatchReport> reports_out_;
  dds::Writer<activesense_msg_Evaluation> evaluations_out_;
  dds::Writer<activesense_msg_ExperimentStatus> status_out_;
  dds::Writer<activesense_msg_Heartbeat> heartbeat_out_;
  dds::WaitSet waitset_;
  LeaseScheduler scheduler_;
  std::map<std::string, std::unique_ptr<ExperimentRun>, std::less<>> runs_;
  bool open_ = false;  // a store transaction holds episodes not yet committed
  Clock::time_point opened_;
  // CPU seconds by stage, for operators and scripts/bench_scale's model of how many workers one
  // learner feeds (status.json "learner_cpu_s"). Read per drain, commit and batch, never per
  // episode; the receive side (Cyclone's threads: take and wire checks) is the process's CPU less
  // the main thread's and less the batches' other threads.
  struct StageCpu {
    double store_s = 0;   // the runs' checks and the store's inserts of the arrived episodes
    double commit_s = 0;  // payload writes and commits
    double batch_s = 0;   // completed batches: store read, LSPI, policy published (all threads:
                          // the solver's run beside the main thread)
    double batch_main_thread_s = 0;  // the main thread's part of batch_s
  };
  StageCpu stage_cpu_;
  std::uint64_t rejected_unknown_ = 0;  // samples of no known experiment
  // Refused heartbeat claims already logged (sender, claimed id), up to a bound.
  static constexpr std::size_t kMaxRefusedHeartbeats = 1024;
  std::set<std::string> refused_heartbeats_;
  std::uint64_t refused_submissions_ = 0;  // hostile ids and conflicting re-submissions
  std::uint64_t experiments_seen_ = 0;     // started, resumed or failed at the start
  std::map<std::string, wire::Ack, std::less<>> acks_;  // the latest Ack per experiment
  std::map<std::string, Delivery, std::less<>> deliveries_;
  std::set<std::string, std::less<>> released_;  // released by this process: late episodes ignored
  Clock::time_point last_republish_{};
};

// In the header: learner_evaluation.cpp retries its store calls the same way.
template <class Write>
auto Learner::with_retries(Write write) -> decltype(write()) {
  // Only the store's own failures (kUnavailable) may pass; bad input fails the same way again.
  auto result = write();
  for (int attempt = 1;
       !result && result.kind() == ErrorKind::kUnavailable && attempt < kStoreAttempts; ++attempt) {
    log(result.error() + "; trying again (" + std::to_string(attempt + 1) + " of " +
        std::to_string(kStoreAttempts) + ")");
    std::this_thread::sleep_for(kStoreBackoff / 10 * (1 << attempt));
    result = write();
  }
  return result;
}

}  // namespace activesense::learner
