// See assignment.hpp.
#include "assignment.hpp"

#include <limits>

namespace activesense::api {

std::vector<Decision> plan_assignments(const std::vector<Placement>& placements,
                                       const std::map<std::string, double>& learner_last_seen_s,
                                       const Clockwork& clock) {
  const auto live = [&](const std::string& learner) {
    const auto it = learner_last_seen_s.find(learner);
    return it != learner_last_seen_s.end() && clock.now_s - it->second <= clock.learner_timeout_s;
  };
  // Silence needs a whole timeout of the API's own watching.
  const bool may_judge_silence = clock.now_s - clock.api_started_s >= clock.learner_timeout_s;
  std::map<std::string, int> load;  // live learners → experiments they run
  for (const auto& [learner, seen] : learner_last_seen_s)
    if (live(learner)) load[learner] = 0;
  for (const Placement& p : placements)
    if (p.state == wire::ExperimentState::kRunning && load.count(p.learner_id))
      ++load[p.learner_id];
  // The least loaded live learner other than `except`, ties by id; empty for none.
  const auto pick = [&](const std::string& except) {
    std::string best;
    int best_load = std::numeric_limits<int>::max();
    for (const auto& [learner, n] : load)
      if (learner != except && n < best_load) best = learner, best_load = n;
    return best;
  };
  std::vector<Decision> out;
  for (const Placement& p : placements) {
    if (p.state == wire::ExperimentState::kRunning) {
      if (live(p.learner_id) || !may_judge_silence) continue;
      if (p.attempts >= p.max_attempts) {
        out.push_back({Decision::Kind::kFail, p.experiment_id, "", p.attempts,
                       "learner " + p.learner_id + " stopped heartbeating; attempt " +
                           std::to_string(p.attempts) + " of " + std::to_string(p.max_attempts)});
        continue;
      }
      const std::string next = pick(p.learner_id);
      if (next.empty()) {
        out.push_back({Decision::Kind::kRequeue, p.experiment_id, "", p.attempts, ""});
      } else {
        ++load[next];
        out.push_back({Decision::Kind::kAssign, p.experiment_id, next, p.attempts, ""});
      }
    } else if (p.state == wire::ExperimentState::kPending) {
      const std::string next = pick("");
      if (next.empty()) continue;
      ++load[next];
      out.push_back({Decision::Kind::kAssign, p.experiment_id, next, p.attempts, ""});
    }
  }
  return out;
}

}  // namespace activesense::api
