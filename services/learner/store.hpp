// The learner's durable sample store in its state directory: an SQLite database (WAL; one
// writing connection, and a checkpointer thread with a connection of its own) and an append-only
// payload file beside it. It holds the experiments the learner accepted, every episode it accepted
// (keyed by experiment and episode index, so a duplicate is refused by the key; the view
// `episodes` shows them by experiment id and index) and the batch
// reports. A learner killed at any point restarts from it with no episode lost or counted twice:
// an episode is in the store entirely or not at all.
//
// Every call reports failure as a value. A transaction whose payload write or commit fails is
// rolled back whole by the store itself (its rows, and its payload bytes cut off the file), so
// after any failed call the store holds exactly what it held at the last successful commit and
// the caller only has to forget what it counted since begin(). Experiment ids are only ever
// wire::ExperimentId (validated); states are wire::ExperimentState, stored as their upper-case
// names. Schema 5 adds each experiment's claim (the learner id it was claimed under, "*" in the
// direct mode; the attempt; whether it was released to another learner), each batch report's
// policy and warm start, and evaluations: what the learner republishes until the API acknowledges
// it. A schema-4 store is migrated forward at open(); older ones are refused.
#pragma once

#include <sqlite3.h>
#include <sys/uio.h>

#include <condition_variable>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "episode/episode.hpp"
#include "status/result.hpp"
#include "wire/experiment_id.hpp"
#include "wire/experiment_state.hpp"
#include "wire/messages.hpp"

namespace activesense::learner {

struct StoredExperiment {
  wire::ExperimentId id;
  std::string config_json;
  std::string warm_start_json;
  wire::ExperimentState state = wire::ExperimentState::kRunning;
  std::string error;
  std::uint64_t rejected = 0;
  std::int32_t attempt = 1;  // the claim's attempt (wire::Experiment::attempt)
  std::string claim = std::string(wire::kAnyLearner);  // the learner id it was claimed under
  bool released =
      false;  // claimed by another learner since: this one neither runs nor publishes it
};

// A batch report as stored: what BatchReport carries besides the claim.
struct StoredReport {
  int batch = 0;
  std::string report_json;
  std::string policy_json;      // the policy file after the batch ("" in a migrated schema-4 row)
  std::string warm_start_json;  // the last batch's only
};

struct StoredEpisode {
  std::uint64_t index = 0;
  std::int64_t policy_version = 0;
  std::string worker_id;
  EpisodeResult episode;
};

// An episode's place in the store without its payload.
struct StoredIndex {
  std::uint64_t index = 0;
  std::int64_t policy_version = 0;
};

class Store {
 public:
  // checkpoint_interval_s: how often the checkpointer copies the WAL into the database file.
  static Result<std::unique_ptr<Store>> open(const std::string& path,
                                             double checkpoint_interval_s = 0.5);
  ~Store();
  Store(const Store&) = delete;
  Store& operator=(const Store&) = delete;

  // False when an experiment of that id is already stored (it is left as it was).
  Result<bool> add_experiment(const StoredExperiment& e);
  Result<std::vector<StoredExperiment>> experiments();
  // The stored experiment of that id, or nothing.
  Result<std::optional<StoredExperiment>> experiment(const wire::ExperimentId& id);
  Status set_state(const wire::ExperimentId& id, wire::ExperimentState state,
                   const std::string& error);
  Status set_rejected(const wire::ExperimentId& id, std::uint64_t rejected);
  Status set_claim(const wire::ExperimentId& id, const std::string& claim, std::int32_t attempt,
                   bool released);

  // Stores a decoded episode message as it came (its flat arrays go to the payload file). False
  // when (experiment, index) is already stored: the duplicate is dropped. An error for an
  // experiment that was not added, or an index of 2^40 or more.
  Result<bool> add_episode(const wire::EpisodeView& m);
  // The same without copying m's flat arrays: they are read by the next write_payload() (or
  // commit()), and must stay valid and unchanged until then. The ingest path: one copy fewer.
  Result<bool> add_episode_in_place(const wire::EpisodeView& m);
  // Writes the payload of the episodes added since the last write (commit() does it first). On
  // failure the whole transaction is rolled back (see rollback()).
  Status write_payload();
  // Episodes [first, first + count) that are stored, in index order.
  Result<std::vector<StoredEpisode>> episodes(const wire::ExperimentId& experiment,
                                              std::uint64_t first, std::uint64_t count);
  // The same without reading payloads: which of them are stored, under which policy version.
  Result<std::vector<StoredIndex>> stored_indices(const wire::ExperimentId& experiment,
                                                  std::uint64_t first, std::uint64_t count);
  Status add_batch_report(const wire::ExperimentId& experiment, const StoredReport& report);
  // The stored reports of batches from_batch and later, in batch order.
  Result<std::vector<StoredReport>> batch_reports(const wire::ExperimentId& experiment,
                                                  int from_batch);
  Result<int> report_count(const wire::ExperimentId& experiment);
  Status add_evaluation(const wire::ExperimentId& experiment, const std::string& results_json);
  Result<std::optional<std::string>> evaluation(const wire::ExperimentId& experiment);
  // Groups the writes in between into one transaction (one commit for many episodes); commit()
  // writes the episodes' bytes to the payload file first. A failed commit rolls back.
  Status begin();
  Status commit();
  // Undoes everything since begin(): its rows, and the payload bytes already written (the file is
  // cut back to its length at begin()). Harmless outside a transaction.
  Status rollback();
  bool in_transaction() const;
  // Rows dropped when the store was opened because their bytes were missing (only after a power
  // loss); their episodes are run again.
  std::uint64_t dropped_at_open() const { return dropped_at_open_; }

 private:
  Store() = default;
  Status exec(const char* sql);
  Result<bool> add(const wire::EpisodeView& m, bool copy);
  // The experiment's row number, the high bits of its episodes' keys (cached: ingest asks for
  // it per episode).
  Result<std::int64_t> experiment_number(std::string_view id);
  std::map<std::string, std::int64_t, std::less<>> numbers_;
  void drop_pending();
  void checkpoint_loop(sqlite3* db, double interval_s);
  sqlite3* db_ = nullptr;
  sqlite3_stmt* insert_episode_ = nullptr;  // prepared once: ingest is the hot path
  // Episode payloads (flat states, actions, rewards) live in an append-only file beside the
  // database, written once per transaction; the rows hold their offsets. Storing them as blobs
  // wrote every byte twice (WAL, then checkpoint) through B-tree pages and capped ingest.
  std::string payload_path_;
  int payload_fd_ = -1;
  std::uint64_t payload_end_ = 0;
  std::uint64_t payload_at_begin_ = 0;  // where rollback() cuts the file back to
  // This transaction's payload, not yet written, in file order: pieces of in-place messages, or
  // of copies_.
  std::vector<iovec> pending_;
  std::vector<std::unique_ptr<char[]>> copies_;
  std::size_t pending_bytes_ = 0;
  std::uint64_t dropped_at_open_ = 0;
  std::mutex checkpoint_mutex_;
  std::condition_variable checkpoint_wake_;
  bool closing_ = false;
  std::thread checkpointer_;
};

}  // namespace activesense::learner
