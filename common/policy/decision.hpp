// What a robot asks of a policy file, once per decision: the greedy action for one augmented state
// and the nine Q-values behind it, and whether a state written as JSON fits the policy's scenario.
// The learner, the workers, `activesense policy act` and an installed robot all call this, so the
// same file and state give the same action and Q-values bit for bit everywhere.
#pragma once

#include <array>
#include <nlohmann/json.hpp>
#include <vector>

#include "policy/augmented_state.hpp"
#include "policy/basis.hpp"
#include "status/result.hpp"

namespace activesense {

struct PolicyDecision {
  SensingAction action = SensingAction::kLookAtBall;
  std::array<double, kSensingActionCount> q_values{};  // φ(s, a)·w in the file's action order
};

// argmax_a φ(s, a)·w, ties to the lowest action index. `weights` has basis.size() entries (a
// policy file that parses guarantees it).
PolicyDecision decide(const Basis& basis, const std::vector<double>& weights,
                      const AugmentedState& s);

// state_from_json, and the state must fit the basis: an opponent basis needs the three opponent
// fields (their default 0 would read as an opponent touching the robot). A basis without the
// opponent ignores them (every episode writes them, 300 cm when there is no opponent).
Result<AugmentedState> state_for_basis(const Basis& basis, const nlohmann::json& state);

// {"action": "marker2", "action_index": 3, "q": [9 numbers]}; numbers print so that they read
// back to the same double.
nlohmann::json decision_to_json(const PolicyDecision& d);

}  // namespace activesense
