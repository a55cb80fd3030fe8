// The opponent's o_d, o_u and distance bound from detections; see opponent_view.hpp.
#include "estimation/opponent_view.hpp"

#include <algorithm>
#include <cmath>

namespace activesense {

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
  // shrank on every frame, ball looks included: a deviation, see docs/history-2026-12.md.) The filter's
  // kick bound shrinks on every frame that does not renew it.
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
    const double d = (unit(opponent->bearing_rad) * opponent->range_cm - b).norm();
    view.distance_cm = std::min(cap_cm, d);
    view.at_least_cm = d;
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
