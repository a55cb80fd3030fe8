// The opponent's o_d, o_u and distance bound from detections; see opponent_view.hpp.
#include "estimation/opponent_view.hpp"

#include <algorithm>
#include <cmath>

namespace activesense {
namespace {

// The kick bound's confidence: a detected opponent is taken to be possibly at the ball unless its
// measured distance from the ball exceeds the kick's reach by this many of the measurement's sds
// (one-sided 99.9 %, the level of the ball filter's gate).
constexpr double kKickBoundSds = 3.09;

// The variance, along the unit vector u (robot frame), of a detection's position: `range_var`
// along its line of sight, (range x bearing sd)² across it (the world's detection model).
double variance_along(Vec2 u, const Detection& d, double range_var, double bearing_sd_rad) {
  const Vec2 sight = unit(d.bearing_rad);
  const double c = u.x * sight.x + u.y * sight.y;
  const double across_sd = d.range_cm * bearing_sd_rad;
  return range_var * c * c + across_sd * across_sd * (1.0 - c * c);
}

}  // namespace

OpponentView initial_opponent_view(double cap_cm) {
  OpponentView v;
  v.distance_cm = cap_cm;
  v.free_distance_cm = cap_cm;
  return v;
}

void update_opponent_view(OpponentView& view, const FrameObservation& obs, bool looking_at_ball,
                          Vec2 ball_estimate_relative_cm, const WorldParams& world, double cap_cm) {
  const Detection* ball = nullptr;
  const Detection* opponent = nullptr;
  double nearest_d2 = 0.0;
  for (int k = 0; k < obs.detection_count; ++k) {
    const Detection& d = obs.detections[k];
    if (d.object == ObjectId::kOpponent) opponent = &d;
    if (d.object != ObjectId::kBall) continue;
    const double d2 = (unit(d.bearing_rad) * d.range_cm - ball_estimate_relative_cm).squared_norm();
    if (ball == nullptr || d2 < nearest_d2) ball = &d, nearest_d2 = d2;
  }
  // The opponent may walk toward the ball at its top speed. o_d and o_u shrink by it only while
  // the robot looks elsewhere (the paper: "If the robot looks at a landmark, then both distances
  // decrease"; docs/simulator.md): a ball look keeps them, so a small o_d means an opponent seen
  // near the ball, not one left unseen while the robot watched the ball. (Until 24 December they
  // shrank on every frame, ball looks included: a deviation, see docs/history-2026-12.md.) The
  // filter's kick bound shrinks on every frame that does not renew it.
  const double shrink = world.opponent_speed_cm_s * world.frame_dt_s();
  if (!looking_at_ball) {
    view.distance_cm = std::max(0.0, view.distance_cm - shrink);
    view.free_distance_cm = std::max(0.0, view.free_distance_cm - shrink);
  }
  view.at_least_cm = std::max(0.0, view.at_least_cm - shrink);
  if (!looking_at_ball || ball == nullptr) {
    view.frames_ball_without_opponent = 0;
    return;
  }
  const Vec2 b = unit(ball->bearing_rad) * ball->range_cm;
  if (opponent != nullptr) {
    const Vec2 apart = unit(opponent->bearing_rad) * opponent->range_cm - b;
    const double d = apart.norm();
    view.distance_cm = std::min(cap_cm, d);
    // A lower bound, not the measured distance: the world measures the opponent with a marker's
    // noise (25 cm sd in range), and an opponent standing at the ball read over 40 cm from it in
    // 26 % of the premise test's frames before the kick, which shut the kicked mode off at the
    // kick itself in a fifth of the far trials (docs/kick-far-2026-12-24.md).
    double sd = 0.0;
    if (d > 0.0) {
      const Vec2 u{apart.x / d, apart.y / d};
      sd = std::sqrt(variance_along(u, *ball,
                                    world.ball_range_variance_cm2 +
                                        world.ball_range_variance_per_cm * ball->range_cm,
                                    world.ball_bearing_sd_rad) +
                     variance_along(u, *opponent,
                                    world.marker_range_sd_cm * world.marker_range_sd_cm,
                                    world.marker_bearing_sd_rad));
    }
    view.at_least_cm = std::max(0.0, d - kKickBoundSds * sd);
    view.frames_ball_without_opponent = 0;
    return;
  }
  // No opponent in view: every opponent is at least as far from the ball as the view's edge.
  const double off_axis = std::abs(wrap_angle(ball->bearing_rad - obs.pan_rad));
  const double edge_cm =
      ball->range_cm * std::sin(std::max(0.0, world.camera_hfov_rad / 2.0 - off_axis));
  view.free_distance_cm = std::min(cap_cm, edge_cm);
  if (++view.frames_ball_without_opponent >= 2)
    view.at_least_cm = std::max(view.at_least_cm, edge_cm);
}

}  // namespace activesense
