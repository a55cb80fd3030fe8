// JSON form of the augmented state; see state_json.hpp.
#include "policy/state_json.hpp"

#include <cmath>

namespace activesense {
namespace {

// One table of the scalar fields keeps writing and reading in step.
template <class S, class F>
void for_each_scalar(S& s, F&& f) {
  f("ball_distance_cm", s.ball_distance_cm, true);
  f("ball_bearing_rad", s.ball_bearing_rad, true);
  f("goal_bearing_rad", s.goal_bearing_rad, true);
  f("robot_entropy", s.robot_entropy, true);
  f("ball_entropy", s.ball_entropy, true);
  f("goal_bearing_entropy", s.goal_bearing_entropy, true);
  f("pan_rad", s.pan_rad, true);
  f("ball_speed_cm_s", s.ball_speed_cm_s, false);
  f("opponent_distance_cm", s.opponent_distance_cm, false);
  f("opponent_free_distance_cm", s.opponent_free_distance_cm, false);
}

}  // namespace

nlohmann::json state_to_json(const AugmentedState& s) {
  nlohmann::json j = nlohmann::json::object();
  for_each_scalar(s, [&](const char* name, const double& v, bool) { j[name] = v; });
  j["target_pan_rad"] = s.target_pan_rad;
  j["ball_held"] = s.ball_held;
  return j;
}

Result<AugmentedState> state_from_json(const nlohmann::json& j) {
  using R = Result<AugmentedState>;
  if (!j.is_object()) return R::failure("a state must be a JSON object");
  AugmentedState s;
  std::string error;
  for_each_scalar(s, [&](const char* name, double& v, bool required) {
    if (!error.empty()) return;
    const auto it = j.find(name);
    if (it == j.end()) {
      if (required) error = std::string("state is missing \"") + name + "\"";
      return;
    }
    if (!it->is_number()) {
      error = std::string("state field \"") + name + "\" must be a number";
      return;
    }
    v = it->get<double>();
    if (!std::isfinite(v) || std::abs(v) > kMaxStateMagnitude)
      error =
          std::string("state field \"") + name + "\" must be finite and at most 1e6 in magnitude";
  });
  if (!error.empty()) return R::failure(error);
  const auto it = j.find("target_pan_rad");
  if (it == j.end() || !it->is_array() || it->size() != kSensingActionCount)
    return R::failure("state field \"target_pan_rad\" must be an array of 9 numbers");
  for (int i = 0; i < kSensingActionCount; ++i) {
    const auto& v = (*it)[i];
    if (!v.is_number() || !std::isfinite(v.get<double>()) ||
        std::abs(v.get<double>()) > kMaxStateMagnitude)
      return R::failure("state field \"target_pan_rad\" must hold 9 finite numbers");
    s.target_pan_rad[i] = v.get<double>();
  }
  if (const auto h = j.find("ball_held"); h != j.end()) {
    if (!h->is_boolean()) return R::failure("state field \"ball_held\" must be true or false");
    s.ball_held = h->get<bool>();
  }
  // Not a structured binding: clang 14 (the fuzz build) cannot capture one in the lambda below.
  for (const auto& item : j.items()) {
    const std::string& key = item.key();
    bool known = key == "target_pan_rad" || key == "ball_held";
    for_each_scalar(s, [&](const char* name, double&, bool) { known = known || key == name; });
    if (!known) return R::failure("state has an unknown field \"" + key + "\"");
  }
  if (s.ball_distance_cm < 0.0) return R::failure("state field \"ball_distance_cm\" must be >= 0");
  return s;
}

}  // namespace activesense
