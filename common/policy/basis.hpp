// The paper's tile-coded linear basis (eq. 6): for every (action, ball-distance interval) a block
// ⟨|θ_b|, H_r, H_b, H_θg, |θ_n|, 1⟩ (plus v_b, o_d, o_u with the opponent), the distance split by
// two tilings offset by 5 cm, each adding 1/2 to the interval it selects: 9 × 6 × 6 = 324 features
// (486 with the opponent). Beyond the paper, optional: a block for the held ball, and the squares
// of the three entropies in every block (so Q can bend with an uncertainty instead of following it
// linearly). Continuous features are scaled to comparable ranges by the scales below;
// the scales travel in the policy file. Pure functions of the state; thread-safe.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "policy/augmented_state.hpp"

namespace activesense {

inline constexpr int kDistanceIntervals = 6;
inline constexpr int kMaxActiveFeatures = 2 * 12;  // two intervals × the largest block

struct Basis {
  bool opponent = false;
  // Beyond the paper: states with the ball held get a block of their own (a seventh "interval")
  // instead of sharing the nearest interval with the approach: 9 × 7 × 6 = 378 features.
  bool held_block = false;
  // Beyond the paper: H_r², H_b², H_θg² (of the scaled entropies) after the paper's six features
  // of every block, before the opponent's: 9 × 6 × 9 = 486 features (648 with the opponent).
  bool entropy_squares = false;
  std::array<double, kDistanceIntervals - 1> tiling_one_edges_cm{20, 30, 40, 50, 60};
  std::array<double, kDistanceIntervals - 1> tiling_two_edges_cm{25, 35, 45, 55, 65};
  double tiling_weight = 0.5;
  // Scales: the feature is value × scale.
  double ball_bearing_scale = 0.3183098861837907;  // 1/π
  double robot_entropy_scale = 0.2;
  double ball_entropy_scale = 0.1;
  double goal_bearing_entropy_scale = 0.25;
  double pan_distance_scale = 0.3183098861837907;  // 1/π
  double ball_speed_scale = 1.0 / 200.0;
  double opponent_distance_scale = 1.0 / 300.0;

  std::string id() const {
    return std::string(opponent ? "kwok-fox-2004-opponent" : "kwok-fox-2004") +
           (held_block ? "+held" : "") + (entropy_squares ? "+sq" : "");
  }
  int block_size() const { return 6 + (entropy_squares ? 3 : 0) + (opponent ? 3 : 0); }
  int interval_count() const { return kDistanceIntervals + (held_block ? 1 : 0); }
  int size() const { return kSensingActionCount * interval_count() * block_size(); }
  std::vector<std::string> feature_names() const;

  // Writes the nonzero features of φ(s, a) (at most kMaxActiveFeatures) and returns their count.
  int features(const AugmentedState& s, SensingAction a, int* index, double* value) const;
  // φ(s, a) · w for every action.
  std::array<double, kSensingActionCount> q_values(const AugmentedState& s, const double* w) const;
};

// The interval (0..5) a tiling puts a distance in.
int distance_interval(const std::array<double, kDistanceIntervals - 1>& edges_cm,
                      double distance_cm);

}  // namespace activesense
