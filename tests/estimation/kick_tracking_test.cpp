// The physics premise of the paper's opponent scenario, checked on the filter, head and world
// alone: a ball kicked at the opponent's speed from 40–150 cm is kept when the camera is on it at
// the kick, and lost far more often when a landmark is looked at during the kick; the estimated
// ball speed v_b shows a watched kick within a few frames. Paired trials: both conditions run on
// the same seeded starts and kicks.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>

#include "control/controllers.hpp"
#include "episode/episode_params.hpp"
#include "estimation/filter.hpp"

namespace activesense {
namespace {

struct Trial {
  bool seen_every_window = true;  // the ball detected in each 0.5 s of the 2 s after the kick
  double mean_error_cm = 0.0;     // estimate vs truth over those 2 s, in the robot's frame
  bool within_at_every_mark = true;  // ... and within two diameters at each 0.5 s mark
  bool lost = false;                 // the episode's blind-look rule fired within 4 s of the kick
  bool speed_seen = false;           // v_b > 100 cm/s within 5 frames of the kick
};

// One trial: the robot starts in its own half facing the target goal with the ball 40–150 cm ahead
// and walks to it as in an episode (it never grabs); after 1 s of watching, the opponent (not
// simulated: the filter is told it may be at the ball) kicks it at 180 cm/s in a uniformly random
// direction. With `watch`, the head stays on the ball; else
// the decision that contains the kick looks at the target goal (it began 0–0.5 s before the kick),
// and every later one at the ball.
Trial run_trial(std::uint64_t seed, bool watch) {
  const WorldParams wp;
  const FilterParams fp;
  const EpisodeParams ep;
  const FieldGeometry field = make_field_geometry(wp);
  Rng setup(seed), world_rng(seed + 1), filter_rng(seed + 2);
  World w;
  w.robot.pose.x_cm = setup.uniform(-150.0, 0.0);
  w.robot.pose.y_cm = setup.uniform(-80.0, 80.0);
  const Vec2 goal = field.target_goal_centre_cm();
  w.robot.pose.theta_rad = (goal - w.robot.pose.position()).angle();
  const double range_cm = setup.uniform(40.0, 150.0);
  const double bearing_rad = setup.uniform(-0.6, 0.6);
  w.ball.position_cm = to_field_frame(w.robot.pose, unit(bearing_rad) * range_cm);
  const double kick_direction_rad = setup.uniform(-kPi, kPi);
  const double landmark_lead_s = setup.uniform(0.0, 0.5);
  const int frames_per_decision = static_cast<int>(std::lround(0.5 * wp.frame_rate_hz));
  const int warmup_frames = static_cast<int>(wp.frame_rate_hz);
  const int kick_frame = warmup_frames;
  const int look_away_from =
      kick_frame - static_cast<int>(std::lround(landmark_lead_s * wp.frame_rate_hz));
  const int two_seconds = static_cast<int>(2.0 * wp.frame_rate_hz);
  const double two_diameters_cm = 4.0 * wp.ball_radius_cm;
  const int after_frames = static_cast<int>(4.0 * wp.frame_rate_hz);

  const ControlParams cp;
  MotionController motion(wp, cp, field);
  motion.reset();
  BallPoseFilter pf(wp, fp, field, /*opponent_plays=*/true);
  const Detection first{ObjectId::kBall, range_cm, bearing_rad};
  pf.reset(w.robot.pose, &first, filter_rng);

  Trial t;
  double error_sum_cm = 0.0;
  int blind_run = 0;
  bool seen_in_window = false, seen_in_decision = false;
  SensingAction decision_action = SensingAction::kLookAtBall;
  for (int f = 0; f < kick_frame + after_frames; ++f) {
    // Decisions of 0.5 s: with a landmark look, one starts at look_away_from.
    const int since = f - look_away_from;
    if (!watch && since >= 0 && since % frames_per_decision == 0) {
      if (f > kick_frame) {
        const bool blind = decision_action == SensingAction::kLookAtBall && !seen_in_decision;
        blind_run = blind ? blind_run + 1 : 0;
        if (blind_run >= ep.lost_ball_after_blind_looks) t.lost = true;
      }
      decision_action = since == 0 ? SensingAction::kLookAtTargetGoal : SensingAction::kLookAtBall;
      seen_in_decision = false;
    }
    if (watch && f > kick_frame && (f - kick_frame) % frames_per_decision == 0) {
      blind_run = seen_in_decision ? 0 : blind_run + 1;
      if (blind_run >= ep.lost_ball_after_blind_looks) t.lost = true;
      seen_in_decision = false;
    }
    if (f == kick_frame)
      w.ball.velocity_cm_s = unit(kick_direction_rad) * wp.opponent_kick_speed_cm_s;
    const SensingAction action = watch ? SensingAction::kLookAtBall : decision_action;
    const HeadCommand head =
        pace_head(head_command(action, pf.estimate(), field, wp), w.robot.pan_rad, wp);
    Commands c;
    c.target_pan_rad = head.pan_rad;
    c.tilt_rad = head.tilt_rad;
    c.head_tracks_ball = head.tracks_ball;
    // The robot walks to the ball as in an episode (turning to follow it), but never grabs.
    motion.command(pf.estimate(), c);
    c.request = MotionRequest::kNone;
    const FrameResult r = step(w, wp, field, c, world_rng);
    pf.update(r.observation, filter_rng);
    bool seen = false;
    for (int k = 0; k < r.observation.detection_count; ++k)
      seen |= r.observation.detections[k].object == ObjectId::kBall &&
              !r.observation.detections[k].false_positive;
    seen_in_decision |= seen;
    if (f < kick_frame) continue;
    const int after = f - kick_frame + 1;  // frames since the kick, this one included
    if (after <= 5 && pf.estimate().ball_velocity_cm_s.norm() > 100.0) t.speed_seen = true;
    seen_in_window |= seen;
    if (after > two_seconds) continue;
    // In the robot's frame: where the ball is relative to the robot is what tracking needs; the
    // field-frame error adds the pose's drift while no landmark is looked at.
    const double err_cm =
        (pf.estimate().ball_relative_cm - to_robot_frame(w.robot.pose, w.ball.position_cm)).norm();
    error_sum_cm += err_cm;
    if (after % frames_per_decision == 0) {
      t.seen_every_window &= seen_in_window;
      t.within_at_every_mark &= err_cm <= two_diameters_cm;
      seen_in_window = false;
    }
  }
  t.mean_error_cm = error_sum_cm / two_seconds;
  return t;
}

struct Counts {
  int trials = 0;
  int kept = 0;             // watching: seen in every 0.5 s, mean error within two diameters
  int seen = 0;             // watching: seen in every 0.5 s
  int within_at_marks = 0;  // watching: within two diameters at every 0.5 s mark (stricter)
  int speed_seen = 0, lost_watching = 0, lost_landmark = 0;
};

class KickTracking : public ::testing::Test {
 protected:
  // 200 paired trials, shared by the three tests (about 3 s).
  static void SetUpTestSuite() {
    const double two_diameters_cm = 4.0 * WorldParams{}.ball_radius_cm;
    counts_ = Counts{};
    for (int i = 0; i < 200; ++i) {
      const std::uint64_t seed = 77000 + 10 * static_cast<std::uint64_t>(i);
      const Trial watched = run_trial(seed, true);
      const Trial away = run_trial(seed, false);
      ++counts_.trials;
      counts_.seen += watched.seen_every_window;
      counts_.kept += watched.seen_every_window && watched.mean_error_cm <= two_diameters_cm;
      counts_.within_at_marks += watched.seen_every_window && watched.within_at_every_mark;
      counts_.speed_seen += watched.speed_seen;
      counts_.lost_watching += watched.lost;
      counts_.lost_landmark += away.lost;
    }
  }
  static Counts counts_;
};
Counts KickTracking::counts_;

// Measured at the defaults (200 trials): kept 156, seen 159. The stricter reading — within two
// diameters at every 0.5 s mark — holds in 97 only, not a majority: at 1–2 m a single detection
// is off by 11–16 cm, and the first frames after a kick lag (reported, not asserted).
TEST_F(KickTracking, AWatchedKickedBallIsSeenEveryHalfSecondWithItsMeanErrorWithinTwoDiameters) {
  const Counts& c = counts_;
  std::cout << "watched kick: seen in every 0.5 s for 2 s and mean error within 16.8 cm in "
            << c.kept << " of " << c.trials << " (seen " << c.seen
            << "; within 16.8 cm at every 0.5 s mark too: " << c.within_at_marks << ")\n";
  EXPECT_GT(c.kept, c.trials * 6 / 10) << c.kept << " of " << c.trials;
}

// Measured: lost 30 watching vs 64 looking at the target goal, of 200.
TEST_F(KickTracking, WatchingAtTheKickAtLeastHalvesTheLostRate) {
  const Counts& c = counts_;
  std::cout << "lost within 4 s of the kick: watching " << c.lost_watching
            << ", looking at the target goal " << c.lost_landmark << " of " << c.trials << "\n";
  EXPECT_GT(c.lost_landmark, 0);
  EXPECT_LE(2 * c.lost_watching, c.lost_landmark)
      << "watching " << c.lost_watching << " vs landmark " << c.lost_landmark;
}

// Measured: 124 of 200.
TEST_F(KickTracking, TheEstimatedSpeedShowsAWatchedKickWithinFiveFrames) {
  const Counts& c = counts_;
  std::cout << "v_b > 100 cm/s within 5 frames of a watched kick: " << c.speed_seen << " of "
            << c.trials << "\n";
  EXPECT_GT(2 * c.speed_seen, c.trials) << c.speed_seen << " of " << c.trials;
}

}  // namespace
}  // namespace activesense
