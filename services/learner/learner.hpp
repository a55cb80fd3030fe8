// activesense-learner: claims experiments that arrive on DDS, hands out episode indices to the live
// workers under leases, validates and stores every episode (once), and after each complete batch
// runs the paper's protocol step (common/training) over the stored episodes in index order, then
// publishes the next policy, a batch report and the status. Restarted, it rebuilds every
// experiment from its store by replaying the stored batches, so it ends with the same weights.
#pragma once

#include <atomic>
#include <chrono>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <vector>

#include "dds/dds.hpp"
#include "dds/messages.hpp"
#include "store.hpp"
#include "training/trainer.hpp"

namespace activesense::learner {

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
};

class Learner {
 public:
  static Result<std::unique_ptr<Learner>> create(const Options& options);
  // Runs until `stop` is set (SIGTERM) or, with exit_when_done, until every experiment ended.
  Status run(const std::atomic<bool>& stop, bool exit_when_done);

 private:
  using Clock = std::chrono::steady_clock;
  struct Lease {
    std::string worker;
    std::uint64_t order_id = 0;
    Clock::time_point deadline;
  };
  struct Run {
    StoredExperiment stored;
    ExperimentConfig config;
    std::unique_ptr<Trainer> trainer;
    std::set<std::uint64_t> stored_in_batch;  // indices of the current batch already stored
    // Every index of the current batch below this one is stored: hand-out scans start here, so
    // a wake-up costs the indices in flight, not the batch size.
    std::uint64_t stored_below = 0;
    std::map<std::uint64_t, Lease> leases;  // index -> who runs it
    std::map<std::int64_t, int> versions_in_batch;
    std::uint64_t live_arrivals = 0;  // episodes of this batch that arrived since the start
    Clock::time_point first_arrival, last_arrival;
    std::size_t reported_in_batch = 0;  // what the last progress status said
    std::uint64_t reported_rejected = 0;
    dds::PolicyMessage policy;
  };

  explicit Learner(Options o) : options_(std::move(o)) {}
  Status accept_experiment(const std::string& id, const std::string& config_json,
                           const std::string& warm_start_json);
  Status start_run(const StoredExperiment& stored, bool replay);
  // m's arrays must stay valid until the store's next write_payload() (they are stored in place).
  void handle_episode(const activesense_msg_EpisodeResult& m);
  void reject(Run* run, const std::string& why);
  Status maybe_complete_batch(Run& run);
  void assign_work(Run& run, Clock::time_point now);
  // The worker's order writer (made on first use), or null until its reader is matched.
  const dds::Writer<activesense_msg_WorkOrder>* order_writer(const std::string& worker);
  void publish_policy(Run& run);
  void publish_status(const Run& run);
  void fail_run(Run& run, const std::string& error);
  bool worker_alive(Clock::time_point last_heartbeat, Clock::time_point now) const {
    return now - last_heartbeat < std::chrono::duration<double>(options_.worker_timeout_s);
  }
  // Orders a worker holds at once, so that it never waits for the next one.
  static constexpr std::size_t kOrdersInHand = 2;
  // The longest an arrived episode waits in an open store transaction (and so in statuses).
  static constexpr auto kCommitEvery = std::chrono::milliseconds(5);

  // Episodes taken on Cyclone's receive thread wait here for the main thread, which owns the
  // store: the receive thread decodes and takes in one go, and wakes the main thread once per
  // burst rather than once per sample (the waitset path cost twice the CPU per episode and
  // contended for the reader's lock). Bounded: when full, samples stay in the reader and the
  // main thread takes them itself.
  using Arrival = dds::OwnedSample<activesense_msg_EpisodeResult>;
  struct Inbox {
    std::mutex mutex;
    std::vector<std::unique_ptr<Arrival>> arrived;
    std::vector<std::unique_ptr<Arrival>> spare;  // samples whose buffers Cyclone reuses
    std::size_t made = 0;  // samples in existence: arrived, spare, or the main thread's share
    bool backlog = false;  // the reader still holds samples the inbox had no room for
    bool quiet = true;     // the main thread's last look found nothing: wake it on an arrival
    bool woken = false;    // raised since the main thread's last look
  };
  bool inbox_quiet() {
    std::lock_guard lock(inbox_.mutex);
    return inbox_.quiet;
  }
  // While episodes stream in, the main thread takes them every kDrainEvery, or at once when
  // kWakeBatch are waiting.
  static constexpr auto kDrainEvery = std::chrono::milliseconds(4);
  static constexpr std::size_t kWakeBatch = 64;
  // The most samples that exist at once (arrived, being stored, or spare): a fixed pool, never
  // freed while the learner runs. Freeing the surplus after a burst and making new ones for the
  // next (malloc on the receive thread, free on the main thread; 10,700 made per 200,000 episodes)
  // showed as heap growth and page faults on the receive thread; the fixed pool took ~10 % off its
  // CPU per episode and ~15 % off the main thread's.
  static constexpr std::size_t kInboxEpisodes = 4096;
  void take_arrivals(dds_entity_t reader);  // on the receive thread
  // Stores what arrived (the inbox, and the reader itself if it holds a backlog); the number
  // stored.
  int store_arrivals(bool& open, Clock::time_point& opened, Clock::time_point now, bool timed_out);

  Options options_;
  std::unique_ptr<Store> store_;
  std::unique_ptr<dds::Participant> participant_;
  Inbox inbox_;                                     // before the reader whose listener fills it
  dds::GuardCondition arrivals_;                    // raised when the inbox turns non-empty
  std::vector<std::unique_ptr<Arrival>> handling_;  // the main thread's share
  dds::Reader<activesense_msg_Experiment> experiments_in_;
  dds::Reader<activesense_msg_EpisodeResult> episodes_in_;
  dds::Reader<activesense_msg_Heartbeat> heartbeats_in_;
  // One writer per live worker, in that worker's order partition (dds::order_partition).
  std::map<std::string, dds::Writer<activesense_msg_WorkOrder>> orders_out_;
  dds::Writer<activesense_msg_Policy> policies_out_;
  dds::Writer<activesense_msg_BatchReport> reports_out_;
  dds::Writer<activesense_msg_ExperimentStatus> status_out_;
  dds::Writer<activesense_msg_Heartbeat> heartbeat_out_;
  dds::WaitSet waitset_;
  std::map<std::string, Run> runs_;
  std::map<std::string, Clock::time_point> workers_;     // last heartbeat
  std::map<std::string, std::set<std::uint64_t>> busy_;  // worker -> outstanding order ids
  std::uint64_t next_order_id_ = 1;
  std::uint64_t rejected_unknown_ = 0;
};

}  // namespace activesense::learner
