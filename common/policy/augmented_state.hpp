// The augmented state of the paper (section IV-B) and the nine sensing actions. This is what a
// sensing policy sees; the estimator and the episode fill it in, a robot's own software can too.
// Plain value types; nothing here depends on the simulator or the filter.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

namespace activesense {

enum class SensingAction : std::uint8_t {
  kLookAtBall = 0,
  kLookAtMarker0,
  kLookAtMarker1,
  kLookAtMarker2,
  kLookAtMarker3,
  kLookAtMarker4,
  kLookAtMarker5,
  kLookAtTargetGoal,
  kLookAtOwnGoal,
};
inline constexpr int kSensingActionCount = 9;

inline constexpr std::array<std::string_view, kSensingActionCount> kSensingActionNames = {
    "ball",    "marker0", "marker1",     "marker2", "marker3",
    "marker4", "marker5", "target_goal", "own_goal"};

inline int index_of(SensingAction a) { return static_cast<int>(a); }
inline SensingAction action_at(int index) { return static_cast<SensingAction>(index); }
inline std::string_view name_of(SensingAction a) { return kSensingActionNames[index_of(a)]; }
inline std::optional<SensingAction> action_named(std::string_view name) {
  for (int i = 0; i < kSensingActionCount; ++i)
    if (kSensingActionNames[i] == name) return action_at(i);
  return std::nullopt;
}

struct AugmentedState {
  double ball_distance_cm = 0.0;                             // d_b
  double ball_bearing_rad = 0.0;                             // θ_b (features use |θ_b|)
  double goal_bearing_rad = 0.0;                             // θ_g
  double robot_entropy = 0.0;                                // H_r, nats
  double ball_entropy = 0.0;                                 // H_b, nats
  double goal_bearing_entropy = 0.0;                         // H_θg, nats
  double pan_rad = 0.0;                                      // current head pan
  std::array<double, kSensingActionCount> target_pan_rad{};  // where each action would point
  // Opponent scenario.
  double ball_speed_cm_s = 0.0;            // v_b
  double opponent_distance_cm = 0.0;       // o_d
  double opponent_free_distance_cm = 0.0;  // o_u
  // Beyond the paper: whether the robot holds the ball (it knows: it ran the grab). Only the
  // basis with held_block uses it.
  bool ball_held = false;
};

}  // namespace activesense
