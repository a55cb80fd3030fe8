// Tile-coded basis of the paper's eq. 6; see basis.hpp.
#include "policy/basis.hpp"

#include <cmath>

namespace activesense {

int distance_interval(const std::array<double, kDistanceIntervals - 1>& edges, double d) {
  int k = 0;
  while (k < kDistanceIntervals - 1 && d >= edges[k]) ++k;
  return k;
}

std::vector<std::string> Basis::feature_names() const {
  std::vector<std::string> names = {"abs_ball_bearing",     "robot_entropy",    "ball_entropy",
                                    "goal_bearing_entropy", "abs_pan_distance", "constant"};
  if (entropy_squares)
    names.insert(names.end(),
                 {"robot_entropy_squared", "ball_entropy_squared", "goal_bearing_entropy_squared"});
  if (opponent)
    names.insert(names.end(), {"ball_speed", "opponent_distance", "opponent_free_distance"});
  return names;
}

int Basis::features(const AugmentedState& s, SensingAction a, int* index, double* value) const {
  const int block = block_size();
  double f[12];
  f[0] = std::abs(s.ball_bearing_rad) * ball_bearing_scale;
  f[1] = s.robot_entropy * robot_entropy_scale;
  f[2] = s.ball_entropy * ball_entropy_scale;
  f[3] = s.goal_bearing_entropy * goal_bearing_entropy_scale;
  f[4] = std::abs(s.target_pan_rad[index_of(a)] - s.pan_rad) * pan_distance_scale;
  f[5] = 1.0;
  int m = 6;
  if (entropy_squares)
    for (int e = 1; e <= 3; ++e) f[m++] = f[e] * f[e];
  if (opponent) {
    f[m++] = s.ball_speed_cm_s * ball_speed_scale;
    f[m++] = s.opponent_distance_cm * opponent_distance_scale;
    f[m++] = s.opponent_free_distance_cm * opponent_distance_scale;
  }
  const int k1 = distance_interval(tiling_one_edges_cm, s.ball_distance_cm);
  const int k2 = distance_interval(tiling_two_edges_cm, s.ball_distance_cm);
  int n = 0;
  const auto emit = [&](int interval, double weight) {
    const int base = (index_of(a) * interval_count() + interval) * block;
    for (int j = 0; j < block; ++j) {
      index[n] = base + j;
      value[n] = weight * f[j];
      ++n;
    }
  };
  if (held_block && s.ball_held) {
    emit(kDistanceIntervals, 1.0);
  } else if (k1 == k2) {
    emit(k1, 2.0 * tiling_weight);
  } else {
    emit(std::min(k1, k2), tiling_weight);
    emit(std::max(k1, k2), tiling_weight);
  }
  return n;
}

std::array<double, kSensingActionCount> Basis::q_values(const AugmentedState& s,
                                                        const double* w) const {
  std::array<double, kSensingActionCount> q{};
  int idx[kMaxActiveFeatures];
  double val[kMaxActiveFeatures];
  for (int a = 0; a < kSensingActionCount; ++a) {
    const int n = features(s, action_at(a), idx, val);
    double sum = 0.0;
    for (int j = 0; j < n; ++j) sum += w[idx[j]] * val[j];
    q[a] = sum;
  }
  return q;
}

}  // namespace activesense
