// Who runs what: the API's scheduling decisions as a pure function of the unfinished experiments,
// the learners' last heartbeats and the time (seconds on any monotonic clock; tests pass a fake
// one). A PENDING experiment goes to the live learner with the fewest running experiments (ties by
// id); a RUNNING one whose learner is silent for timeout_s goes to another live learner with the
// next attempt, back to PENDING when there is none, or FAILED with the reason once max_attempts are
// used up. Silence is counted from the API's own start at the earliest: an API that was down has
// seen no heartbeat yet and must not take that for silence. No learner at all is not an error: the
// experiment stays PENDING. The bridge carries the decisions out (one transaction each).
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "wire/experiment_state.hpp"

namespace activesense::api {

struct Placement {
  std::string experiment_id;
  wire::ExperimentState state = wire::ExperimentState::kPending;  // PENDING or RUNNING
  std::string learner_id;                                         // when RUNNING
  std::int64_t attempts = 0, max_attempts = 3;
};

struct Decision {
  enum class Kind { kAssign, kRequeue, kFail };
  Kind kind = Kind::kAssign;
  std::string experiment_id;
  std::string learner_id;              // kAssign: the learner that takes it
  std::int64_t expected_attempts = 0;  // the attempts it had when decided (the update checks it)
  std::string reason;                  // kFail
};

struct Clockwork {
  double now_s = 0;
  double api_started_s = 0;
  double learner_timeout_s = 5;
};

// Learners by id with the time of their last heartbeat. In creation order of `placements`.
std::vector<Decision> plan_assignments(const std::vector<Placement>& placements,
                                       const std::map<std::string, double>& learner_last_seen_s,
                                       const Clockwork& clock);

}  // namespace activesense::api
