// estimation/opponent_view: which ball detection o_d, o_u and the kick bound read, and how one
// missed opponent detection is not taken for an opponent far from the ball (review of #14).
#include "estimation/opponent_view.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace activesense {
namespace {

FrameObservation frame(std::initializer_list<Detection> ds) {
  FrameObservation obs;
  for (const Detection& d : ds) obs.detections[obs.detection_count++] = d;
  return obs;
}

constexpr double kCap = 300.0;

TEST(OpponentView, StartsUnknownSoKicksAreExpected) {
  const OpponentView v = initial_opponent_view(kCap);
  EXPECT_EQ(v.distance_cm, kCap);
  EXPECT_EQ(v.free_distance_cm, kCap);
  EXPECT_TRUE(kick_possible(v, FilterParams{}));
}

TEST(OpponentView, BothSeenSetsTheDistanceFromTheBallNearestTheEstimate) {
  const WorldParams wp;
  OpponentView v = initial_opponent_view(kCap);
  // The real ball at 100 cm straight ahead, the opponent 20 cm behind it; a false positive at
  // 350 cm (added last, as the world adds it) must not be taken for the ball.
  const FrameObservation obs = frame({{ObjectId::kBall, 100.0, 0.0, false},
                                      {ObjectId::kOpponent, 120.0, 0.0, false},
                                      {ObjectId::kBall, 350.0, 0.1, true}});
  update_opponent_view(v, obs, true, {98.0, 1.0}, wp, kCap);
  EXPECT_NEAR(v.distance_cm, 20.0, 1e-9);
  EXPECT_EQ(v.at_least_cm, 0.0);  // 20 cm measured is within the noise of 0
  EXPECT_TRUE(kick_possible(v, FilterParams{}));
}

// An opponent standing at the ball 120 cm away (centres 17 cm apart, as it stands to kick) but
// measured 50 cm from it: its range alone has an sd of 25 cm, so the measured distance exceeded
// the kick's reach in about half of such frames, and the bound — set to the measured distance
// until 24 December — shut the kicked mode off at the kick (docs/kick-far-2026-12-24.md).
TEST(OpponentView, AnOpponentMeasuredWithinItsNoiseOfTheBallMayStillKick) {
  const WorldParams wp;
  const FilterParams fp;
  OpponentView v = initial_opponent_view(kCap);
  const FrameObservation obs =
      frame({{ObjectId::kBall, 120.0, 0.0, false}, {ObjectId::kOpponent, 170.0, 0.0, false}});
  update_opponent_view(v, obs, true, {120.0, 0.0}, wp, kCap);
  EXPECT_NEAR(v.distance_cm, 50.0, 1e-9);  // o_d stays the measured distance
  // Along the line of sight: sd sqrt(25² + 25 + 0.8 · 120) = 27.3 cm; 50 - 3.09 sd < 0.
  EXPECT_EQ(v.at_least_cm, 0.0);
  EXPECT_TRUE(kick_possible(v, fp));
}

// ... while one measured far beyond its noise is ruled out: 150 cm behind the ball along the line
// of sight (sd 27.3 cm) leaves a bound of 150 - 3.09 · 27.3 = 65.6 cm; 150 cm beside it, where
// the opponent's range noise counts in part, somewhat more.
TEST(OpponentView, AnOpponentMeasuredFarBeyondItsNoiseRulesAKickOut) {
  const WorldParams wp;
  const FilterParams fp;
  OpponentView behind = initial_opponent_view(kCap);
  update_opponent_view(
      behind,
      frame({{ObjectId::kBall, 120.0, 0.0, false}, {ObjectId::kOpponent, 270.0, 0.0, false}}), true,
      {120.0, 0.0}, wp, kCap);
  const double along_sd = std::sqrt(25.0 * 25.0 + 25.0 + 0.8 * 120.0);
  EXPECT_NEAR(behind.at_least_cm, 150.0 - 3.09 * along_sd, 1e-9);
  EXPECT_FALSE(kick_possible(behind, fp));
  OpponentView beside = initial_opponent_view(kCap);
  const double bearing = std::atan2(150.0, 120.0);
  update_opponent_view(beside,
                       frame({{ObjectId::kBall, 120.0, 0.0, false},
                              {ObjectId::kOpponent, std::hypot(120.0, 150.0), bearing, false}}),
                       true, {120.0, 0.0}, wp, kCap);
  EXPECT_NEAR(beside.distance_cm, 150.0, 1e-9);
  EXPECT_GT(beside.at_least_cm, 150.0 - 3.09 * along_sd);
  EXPECT_LT(beside.at_least_cm, 150.0);
  EXPECT_FALSE(kick_possible(beside, fp));
}

// Bad input: a NaN or infinite opponent range leaves a finite bound (an infinite one, as until 24
// December, shrinks at the walking speed for ever and never lets a kick in again; a NaN one
// compares false with everything).
TEST(OpponentView, ANonFiniteDetectionLeavesAFiniteBound) {
  const WorldParams wp;
  for (const double bad : {std::nan(""), HUGE_VAL}) {
    OpponentView v = initial_opponent_view(kCap);
    update_opponent_view(
        v, frame({{ObjectId::kBall, 120.0, 0.0, false}, {ObjectId::kOpponent, bad, 0.0, false}}),
        true, {120.0, 0.0}, wp, kCap);
    // A reading that proves nothing: the bound stays at "may be at the ball", o_d at the cap.
    EXPECT_EQ(v.at_least_cm, 0.0) << bad;
    EXPECT_EQ(v.distance_cm, kCap) << bad;
    EXPECT_TRUE(kick_possible(v, FilterParams{})) << bad;
  }
}

// The filter's kick bound is its own number (FilterParams: a robot's filter knows no simulated
// world); validate_config refuses a config whose world reaches farther. This fails when the
// defaults drift apart: the bound must cover the world's kick reach (nose ahead of the centre,
// reach, a frame's walk: 20.7 cm) without reaching a centimetre past it.
TEST(OpponentView, TheDefaultKickBoundIsTheWorldsKickReach) {
  const WorldParams wp;
  const FilterParams fp;
  const double reach_cm =
      wp.grab_window_ahead_cm + wp.opponent_reach_cm + wp.opponent_speed_cm_s * wp.frame_dt_s();
  EXPECT_GE(fp.ball_kick_possible_within_cm, reach_cm);
  EXPECT_LT(fp.ball_kick_possible_within_cm, reach_cm + 1.0);
}

TEST(OpponentView, OneFrameWithoutTheOpponentDoesNotRuleOutAKick) {
  const WorldParams wp;
  const FilterParams fp;
  OpponentView v = initial_opponent_view(kCap);
  // The ball 200 cm ahead on the camera's axis: the view's edge is far from it.
  const FrameObservation ball_only = frame({{ObjectId::kBall, 200.0, 0.0, false}});
  update_opponent_view(v, ball_only, true, {200.0, 0.0}, wp, kCap);
  EXPECT_GT(v.free_distance_cm, fp.ball_kick_possible_within_cm);  // o_u reads every frame
  EXPECT_EQ(v.at_least_cm, 0.0);  // one frame: the opponent may have been missed (p 0.1)
  EXPECT_TRUE(kick_possible(v, fp));
  update_opponent_view(v, ball_only, true, {200.0, 0.0}, wp, kCap);
  EXPECT_GT(v.at_least_cm, fp.ball_kick_possible_within_cm);
  EXPECT_FALSE(kick_possible(v, fp));
}

TEST(OpponentView, AFrameWithTheOpponentOrALookElsewhereRestartsTheCount) {
  const WorldParams wp;
  OpponentView v = initial_opponent_view(kCap);
  const FrameObservation ball_only = frame({{ObjectId::kBall, 200.0, 0.0, false}});
  update_opponent_view(v, ball_only, true, {200.0, 0.0}, wp, kCap);
  update_opponent_view(v, frame({}), false, {200.0, 0.0}, wp, kCap);  // looked at a marker
  update_opponent_view(v, ball_only, true, {200.0, 0.0}, wp, kCap);
  EXPECT_EQ(v.at_least_cm, 0.0);
}

TEST(OpponentView, TheBoundShrinksAtTheOpponentsWalkingSpeed) {
  const WorldParams wp;
  OpponentView v = initial_opponent_view(kCap);
  const FrameObservation ball_only = frame({{ObjectId::kBall, 200.0, 0.0, false}});
  update_opponent_view(v, ball_only, true, {200.0, 0.0}, wp, kCap);
  update_opponent_view(v, ball_only, true, {200.0, 0.0}, wp, kCap);
  const double bound = v.at_least_cm;
  for (int k = 0; k < 30; ++k) update_opponent_view(v, frame({}), false, {200.0, 0.0}, wp, kCap);
  EXPECT_NEAR(v.at_least_cm, bound - 30 * wp.opponent_speed_cm_s * wp.frame_dt_s(), 1e-9);
  // o_d shrinks only over the 30 looks elsewhere (the paper), not over the two ball looks.
  EXPECT_NEAR(v.distance_cm, kCap - 30 * wp.opponent_speed_cm_s * wp.frame_dt_s(), 1e-9);
}

TEST(OpponentView, ABallLookKeepsTheOpponentSeenNearTheBall) {
  const WorldParams wp;
  OpponentView v = initial_opponent_view(kCap);
  update_opponent_view(
      v, frame({{ObjectId::kBall, 100.0, 0.0, false}, {ObjectId::kOpponent, 120.0, 0.0, false}}),
      true, {100.0, 0.0}, wp, kCap);
  ASSERT_NEAR(v.distance_cm, 20.0, 1e-9);
  // Watching the ball without seeing the opponent again (a blurred frame, then the ball alone)
  // neither forgets nor shrinks o_d; o_u reads the view's edge.
  update_opponent_view(v, frame({}), true, {100.0, 0.0}, wp, kCap);
  update_opponent_view(v, frame({{ObjectId::kBall, 100.0, 0.0, false}}), true, {100.0, 0.0}, wp,
                       kCap);
  EXPECT_NEAR(v.distance_cm, 20.0, 1e-9);
  EXPECT_NEAR(v.free_distance_cm, 100.0 * std::sin(wp.camera_hfov_rad / 2.0), 1e-9);
  // A look elsewhere shrinks both by the opponent's walk in one frame.
  const double o_u = v.free_distance_cm;
  update_opponent_view(v, frame({}), false, {100.0, 0.0}, wp, kCap);
  EXPECT_NEAR(v.distance_cm, 20.0 - wp.opponent_speed_cm_s * wp.frame_dt_s(), 1e-9);
  EXPECT_NEAR(v.free_distance_cm, o_u - wp.opponent_speed_cm_s * wp.frame_dt_s(), 1e-9);
}

}  // namespace
}  // namespace activesense
