// The learner's durable record of its experiments' evaluation phases: an SQLite database
// (evaluation.sqlite beside samples.sqlite in the state directory, WAL, synchronous=NORMAL: it
// survives a killed learner; a power loss may only drop the last commits, whose episodes are run
// again) with one row per evaluation episode, keyed by (experiment, task, index), holding the
// episode's facts. A file of its own rather than tables in the sample store: the sample store's
// transactions stay open across arrivals on the ingest path, and this one's rows are few (tens of
// thousands per experiment) and written in small transactions of their own.
#pragma once

#include <sqlite3.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "episode/episode.hpp"
#include "status/result.hpp"
#include "wire/experiment_id.hpp"

namespace activesense::learner {

struct EvaluationEpisode {
  std::uint32_t task = 0;
  std::uint64_t index = 0;
  std::string worker_id;
  EpisodeResult facts;  // seed, outcome, miss distance, return, duration; no transitions
};

class EvaluationStore {
 public:
  static Result<std::unique_ptr<EvaluationStore>> open(const std::string& path);
  ~EvaluationStore();
  EvaluationStore(const EvaluationStore&) = delete;
  EvaluationStore& operator=(const EvaluationStore&) = delete;

  // In one transaction; a copy of a stored (experiment, task, index) is dropped by the key. On
  // failure nothing of it is stored.
  Status add(const wire::ExperimentId& experiment, const std::vector<EvaluationEpisode>& episodes);
  // The stored indices of one task, ascending.
  Result<std::vector<std::uint64_t>> indices(const wire::ExperimentId& experiment,
                                             std::uint32_t task);
  // The stored episodes of one task, in index order.
  Result<std::vector<EvaluationEpisode>> episodes(const wire::ExperimentId& experiment,
                                                  std::uint32_t task);

 private:
  EvaluationStore() = default;
  Status exec(const char* sql);
  sqlite3* db_ = nullptr;
};

}  // namespace activesense::learner
