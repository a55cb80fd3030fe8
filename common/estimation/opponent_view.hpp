// What the camera tells the robot about the opponent relative to the ball, frame by frame: the
// paper's o_d (distance from the ball to the opponent when both are seen) and o_u (distance from
// the ball to the edge of the view when the ball is seen without the opponent), and, for the ball
// filter's kicked mode, a lower bound on the opponent's distance from the ball (kicks are expected
// only while it may be at the ball). One implementation for the episode and the premise tests, so
// that the tests measure the filter as the episode gates it.
#pragma once

#include "estimation/filter_params.hpp"
#include "geometry/geometry.hpp"
#include "sim/params.hpp"
#include "sim/world.hpp"

namespace activesense {

struct OpponentView {
  double distance_cm = 0.0;       // o_d, capped
  double free_distance_cm = 0.0;  // o_u, capped
  // Lower bound on the opponent's distance from the ball (uncapped); 0 = it may be at the ball.
  // From a frame that sees both: the measured distance less 3.09 sds of its measurement noise.
  double at_least_cm = 0.0;
  // Consecutive frames of looking at the ball with the ball seen and no opponent detected: the
  // bound rises on that evidence only from the second such frame, since the opponent in view is
  // missed in 1 of 10 frames (two misses in a row: 1 in 100).
  int frames_ball_without_opponent = 0;
};

// The start of an episode: o_d and o_u at their cap (nothing seen), the bound unknown (0).
OpponentView initial_opponent_view(double cap_cm);

// One frame. `looking_at_ball`: the sensing action was the ball (o_d, o_u and the bound are read
// only from such looks). `ball_estimate_relative_cm`: the filter's ball after this frame's update,
// in the robot frame; of several ball detections (a false positive is added last, anywhere up to
// the camera's range) the one nearest it is taken for the ball.
void update_opponent_view(OpponentView& view, const FrameObservation& obs, bool looking_at_ball,
                          Vec2 ball_estimate_relative_cm, const WorldParams& world, double cap_cm);

// Whether the filter should expect kicks now.
inline bool kick_possible(const OpponentView& view, const FilterParams& params) {
  return view.at_least_cm <= params.ball_kick_possible_within_cm;
}

}  // namespace activesense
