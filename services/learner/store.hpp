// The learner's durable sample store: an SQLite file of its own in its state directory (WAL, one
// connection), holding the experiments it accepted, every episode it accepted (whole, keyed by
// experiment and episode index, so a duplicate is refused by the key) and the batch reports. A
// learner killed at any point restarts from it with no episode lost or counted twice: an episode
// is in the store entirely or not at all.
#pragma once

#include <sqlite3.h>

#include <cstdint>
#include <string>
#include <vector>

#include "activesense.h"
#include "episode/episode.hpp"
#include "status/result.hpp"

namespace activesense::learner {

struct StoredExperiment {
  std::string id;
  std::string config_json;
  std::string warm_start_json;
  std::string state;  // running | done | failed
  std::string error;
  std::uint64_t rejected = 0;
};

struct StoredEpisode {
  std::uint64_t index = 0;
  std::int64_t policy_version = 0;
  std::string worker_id;
  EpisodeResult episode;
};

class Store {
 public:
  static Result<std::unique_ptr<Store>> open(const std::string& path);
  ~Store();
  Store(const Store&) = delete;
  Store& operator=(const Store&) = delete;

  // False when an experiment of that id is already stored.
  Result<bool> add_experiment(const StoredExperiment& e);
  Result<std::vector<StoredExperiment>> experiments();
  Status set_state(const std::string& id, const std::string& state, const std::string& error);
  Status set_rejected(const std::string& id, std::uint64_t rejected);

  // Stores a checked episode message as it came (its flat arrays become the blobs). False when
  // (experiment, index) is already stored: the duplicate is dropped.
  Result<bool> add_episode(const activesense_msg_EpisodeResult& m);
  // Episodes [first, first + count) that are stored, in index order.
  Result<std::vector<StoredEpisode>> episodes(const std::string& experiment, std::uint64_t first,
                                              std::uint64_t count);
  Status add_batch_report(const std::string& experiment, int batch, const std::string& json);
  // Groups the writes in between into one transaction (one commit for many episodes).
  Status begin() { return exec("BEGIN;"); }
  Status commit() { return exec("COMMIT;"); }

 private:
  Store() = default;
  Status exec(const char* sql);
  sqlite3* db_ = nullptr;
  sqlite3_stmt* insert_episode_ = nullptr;  // prepared once: ingest is the hot path
};

}  // namespace activesense::learner
