// One decision of a linear policy; see decision.hpp.
#include "policy/decision.hpp"

#include <string>

#include "policy/state_json.hpp"

namespace activesense {

PolicyDecision decide(const Basis& basis, const std::vector<double>& weights,
                      const AugmentedState& s) {
  PolicyDecision d;
  d.q_values = basis.q_values(s, weights.data());
  int best = 0;
  for (int a = 1; a < kSensingActionCount; ++a)
    if (d.q_values[a] > d.q_values[best]) best = a;
  d.action = action_at(best);
  return d;
}

Result<AugmentedState> state_for_basis(const Basis& basis, const nlohmann::json& state) {
  using R = Result<AugmentedState>;
  auto s = state_from_json(state);
  if (!s) return s;
  if (basis.opponent)
    for (const char* field :
         {"ball_speed_cm_s", "opponent_distance_cm", "opponent_free_distance_cm"})
      if (!state.contains(field))
        return R::failure(std::string("state is missing \"") + field + "\": the policy's basis " +
                          basis.id() + " is for the scenario with an opponent");
  return s;
}

nlohmann::json decision_to_json(const PolicyDecision& d) {
  return {{"action", std::string(name_of(d.action))},
          {"action_index", index_of(d.action)},
          {"q", d.q_values}};
}

}  // namespace activesense
