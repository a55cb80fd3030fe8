// Where an episode starts, as far as the parameters decide it: a hand-placed start, and whether the
// start regions leave room to draw one (pure geometry of WorldParams). Kept apart from the world's
// step so that the configuration room validates a configuration without linking the simulator.
#pragma once

#include "geometry/geometry.hpp"
#include "sim/params.hpp"
#include "status/result.hpp"

namespace activesense {

// A chosen start (the paper's real-robot protocol places robot and ball by hand).
struct StartPlacement {
  Pose robot;
  Vec2 ball_cm;
};

// Start placement is rejection sampling (a ball at least ball_start_min_robot_distance_cm from
// the robot, an opponent clear of both). Two guards keep it from looping for ever:
// check_start_placement refuses parameters under which a draw succeeds in fewer than
// kMinStartAcceptance of the tries in the worst case (the robot at the field's centre, which
// covers the most of the ball's region), and make_start_world gives up with an error after
// kMaxStartPlacementTries draws. With a checked configuration the second guard fails with
// probability below (1 - 0.01)^10000 ~ 1e-44 per episode; it is there for what is not checked.
inline constexpr double kMinStartAcceptance = 0.01;
inline constexpr int kMaxStartPlacementTries = 10000;

// The worst-case share of draws that place the ball (and the opponent, with one) successfully.
double worst_start_acceptance(const WorldParams& params, bool with_opponent);

// An error naming the fields (and the largest value that fits) when the start regions are empty
// or a placement would succeed too rarely.
Status check_start_placement(const WorldParams& params, bool with_opponent);

}  // namespace activesense
