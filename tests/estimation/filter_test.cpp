// The estimator: pose error bounded with marker views and growing without; entropies fall after
// looking at the matching objects and rise when looking away; the ball Kalman filter is consistent
// and leaves every particle's ball covariance exactly symmetric after a correction; the ball's
// algebra four particles at a time (AVX) gives the bits of two at a time (SSE2).
#include "estimation/filter.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <iomanip>
#include <iostream>
#include <sstream>
#include <vector>

#include "control/controllers.hpp"

namespace activesense {
namespace {

struct Drive {
  WorldParams world;
  FilterParams filter;
  FieldGeometry field = make_field_geometry(world);
  World w;
  Rng world_rng, filter_rng;
  BallPoseFilter pf;
  explicit Drive(std::uint64_t seed, FilterParams fp = {})
      : filter(fp), world_rng(seed), filter_rng(seed + 1000), pf(world, filter, field) {
    w.robot.pose = {-100, -40, 0.3};
    w.ball.position_cm = {60, 30};
    const Detection ball{ObjectId::kBall, (w.ball.position_cm - w.robot.pose.position()).norm(),
                         wrap_angle((w.ball.position_cm - w.robot.pose.position()).angle() -
                                    w.robot.pose.theta_rad)};
    pf.reset(w.robot.pose, &ball, filter_rng);
  }
  // Walks a circle for `seconds`, pointing the head as `action` says at every frame.
  void walk(double seconds, const std::function<SensingAction()>& action, bool blind = false) {
    for (int i = 0; i < static_cast<int>(seconds * 30); ++i) {
      const Estimate e = pf.estimate();
      const HeadCommand h = head_command(action(), e, field, world);
      Commands c;
      c.walk_velocity = {15, 0, 0.25};
      c.target_pan_rad = h.pan_rad;
      c.tilt_rad = h.tilt_rad;
      c.head_tracks_ball = h.tracks_ball;
      FrameResult r = step(w, world, field, c, world_rng);
      if (blind) r.observation.detection_count = 0;
      pf.update(r.observation, filter_rng);
    }
  }
  double pose_error() const {
    return (pf.estimate().pose.position() - w.robot.pose.position()).norm();
  }
  // The landmark closest in angle to the robot's heading, under the estimate.
  SensingAction nearest_landmark() const {
    const auto pans = target_pans(pf.estimate(), field, world);
    int best = 1;
    for (int a = 1; a < kSensingActionCount; ++a)
      if (std::abs(pans[a]) < std::abs(pans[best])) best = a;
    return action_at(best);
  }
};

TEST(ParticleFilter, PoseErrorBoundedWithMarkersAndGrowsWithout) {
  double with_markers = 0, without = 0;
  const int runs = 12;
  for (int s = 0; s < runs; ++s) {
    Drive a(10 + s);
    a.walk(40, [&] { return a.nearest_landmark(); });
    with_markers += a.pose_error();
    Drive b(10 + s);
    b.walk(
        40, [&] { return b.nearest_landmark(); }, /*blind=*/true);
    without += b.pose_error();
  }
  with_markers /= runs;
  without /= runs;
  EXPECT_LT(with_markers, 30.0);
  EXPECT_GT(without, 2.0 * with_markers);
}

TEST(ParticleFilter, EntropiesFallWhenLookingAtTheirObjectsAndRiseWhenLookingAway) {
  double hr_look = 0, hr_away = 0, hg_look = 0, hg_away = 0, hb_look = 0, hb_away = 0;
  const int runs = 8;
  for (int s = 0; s < runs; ++s) {
    FilterParams fp;
    fp.initial_belief_sd_cm = 40;
    Drive markers(50 + s, fp);
    markers.walk(6, [&] { return markers.nearest_landmark(); });
    const Entropies hm = markers.pf.entropies(markers.filter_rng);
    Drive ball(50 + s, fp);
    ball.walk(6, [] { return SensingAction::kLookAtBall; });
    const Entropies hb = ball.pf.entropies(ball.filter_rng);
    hr_look += hm.robot, hr_away += hb.robot;
    hg_look += hm.goal_bearing, hg_away += hb.goal_bearing;
    hb_look += hb.ball, hb_away += hm.ball;
  }
  EXPECT_LT(hr_look, hr_away);
  EXPECT_LT(hg_look, hg_away);
  EXPECT_LT(hb_look, hb_away);
}

TEST(ParticleFilter, EntropyRisesWhileLookingAway) {
  Drive r(77);
  r.walk(8, [&] { return r.nearest_landmark(); });
  const Entropies before = r.pf.entropies(r.filter_rng);
  r.walk(
      8, [&] { return r.nearest_landmark(); }, /*blind=*/true);
  const Entropies after = r.pf.entropies(r.filter_rng);
  EXPECT_GT(after.robot, before.robot);
  EXPECT_GT(after.goal_bearing, before.goal_bearing);
  EXPECT_GT(after.ball, before.ball);
}

TEST(BallKalmanFilter, NormalisedEstimationErrorWithinChiSquareBounds) {
  // Known robot pose and a ball at rest: the filter's model matches the truth, so the average NEES
  // over M runs (2 dof) must lie in the two-sided 95 % chi-square interval of 2M dof, divided by M.
  const int runs = 300;
  double nees_sum = 0.0;
  WorldParams world;
  world.false_positive_probability = 0.0;
  FilterParams fp;
  fp.particle_count = 1;
  fp.initial_belief_sd_cm = 0.0;
  fp.initial_belief_sd_rad = 0.0;
  fp.motion_noise_scale = 0.0;
  fp.ball_accel_sd_cm_s2 = 1e-3;
  fp.ball_initial_velocity_sd_cm_s = 1e-3;
  const FieldGeometry field = make_field_geometry(world);
  for (int s = 0; s < runs; ++s) {
    Rng rng(900 + s);
    World w;
    w.robot.pose = {-100, 0, 0};
    w.ball.position_cm = {rng.uniform(0, 100), rng.uniform(-60, 60)};
    BallPoseFilter pf(world, fp, field);
    pf.reset(w.robot.pose, nullptr, rng);
    bool first = true;
    for (int i = 0; i < 20; ++i) {
      Commands c;
      const Vec2 rel = to_robot_frame(w.robot.pose, w.ball.position_cm);
      c.target_pan_rad = rel.angle();
      c.tilt_rad = -std::atan2(world.camera_height_cm, rel.norm());
      w.robot.pan_rad = rel.angle();
      FrameResult r = step(w, world, field, c, rng);
      w.robot.pose = {-100, 0, 0};
      if (first) {
        for (int k = 0; k < r.observation.detection_count; ++k)
          if (r.observation.detections[k].object == ObjectId::kBall) {
            pf.reset(w.robot.pose, &r.observation.detections[k], rng);
            first = false;
          }
        continue;
      }
      pf.update(r.observation, rng);
    }
    ASSERT_FALSE(first);
    const Eigen::Vector2d err =
        pf.ball_mean(0).head<2>() - Eigen::Vector2d(w.ball.position_cm.x, w.ball.position_cm.y);
    const Eigen::Matrix2d P = pf.ball_cov(0).topLeftCorner<2, 2>();
    nees_sum += err.dot(P.ldlt().solve(err));
  }
  const double mean = nees_sum / runs;
  std::cout << "mean NEES over " << runs << " runs: " << std::setprecision(17) << mean
            << " (2 dof; bounds " << 533.2 / runs << " .. " << 670.6 / runs << ")\n";
  // chi2(600) 2.5 % and 97.5 % quantiles: 533.2 and 670.6.
  EXPECT_GT(mean, 533.2 / runs);
  EXPECT_LT(mean, 670.6 / runs);
}

TEST(BallKalmanFilter, CovarianceIsExactlySymmetricAfterEveryCorrection) {
  // An in-place `0.5 * (P + Pᵀ)` reads elements it has already overwritten and leaves P off its
  // transpose in the last bits; the correction must give both halves the same value.
  Drive d(77);
  int corrected_frames = 0;
  for (int i = 0; i < 90; ++i) {
    const Estimate e = d.pf.estimate();
    const HeadCommand h = head_command(SensingAction::kLookAtBall, e, d.field, d.world);
    Commands c;
    c.walk_velocity = {15, 0, 0.25};
    c.target_pan_rad = h.pan_rad;
    c.tilt_rad = h.tilt_rad;
    c.head_tracks_ball = h.tracks_ball;
    const FrameResult r = step(d.w, d.world, d.field, c, d.world_rng);
    d.pf.update(r.observation, d.filter_rng);
    bool ball_seen = false;
    for (int k = 0; k < r.observation.detection_count; ++k)
      ball_seen = ball_seen || r.observation.detections[k].object == ObjectId::kBall;
    if (!ball_seen) continue;
    ++corrected_frames;
    for (int p = 0; p < d.pf.particle_count(); ++p) {
      const Eigen::Matrix4d P = d.pf.ball_cov(p);
      ASSERT_TRUE(P == P.transpose()) << "frame " << i << ", particle " << p << ":\n" << P;
    }
  }
  EXPECT_GT(corrected_frames, 30);
}

// One particle at a known pose with exact odometry and no false positives: what the ball's modes
// do, apart from the pose's uncertainty.
FilterParams with_the_pose_known(WorldParams& world) {
  world.odometry_along_sd_cm_per_m = world.odometry_across_sd_cm_per_m = 0.0;
  world.odometry_heading_sd_rad_per_m = world.odometry_turn_sd_per_rad = 0.0;
  world.false_positive_probability = 0.0;
  FilterParams fp;
  fp.particle_count = 1;
  fp.initial_belief_sd_cm = fp.initial_belief_sd_rad = 0.0;
  fp.random_particle_fraction = 0.0;
  return fp;
}

// A kicked ball rolling into our walking robot, watched until just before the contact and then
// predicted blind: the filter's bounce must match the world's, which reflects the velocity relative
// to the body (the body walking at 25 cm/s into a ball slowed to 78 cm/s: it leaves at 25 + 0.5 ·
// 103 ≈ 76 cm/s, 73.5 three frames later). Reflecting the absolute velocity, as a wall would, gave
// the filter 38.6 cm/s there.
TEST(BallKalmanFilter, ABallMeetingTheWalkingBodyBouncesRelativeToIt) {
  WorldParams world;
  // The pose known and the ball's detections nearly exact, so that the filter's velocity before
  // the contact is the truth's and the bounce alone can part them.
  world.ball_range_variance_cm2 = 1.0;
  world.ball_range_variance_per_cm = 0.0;
  world.ball_bearing_sd_rad = 0.005;
  const FilterParams fp = with_the_pose_known(world);
  const FieldGeometry field = make_field_geometry(world);
  World w;
  w.robot.pose = {-100, 0, 0};
  w.robot.velocity = {world.max_forward_cm_s, 0, 0};
  w.ball.position_cm = {60, 0};
  Rng world_rng(31), filter_rng(32);
  BallPoseFilter pf(world, fp, field, /*opponent_plays=*/true);
  const Detection first{ObjectId::kBall, 160.0, 0.0};
  pf.reset(w.robot.pose, &first, filter_rng);
  const int kick_frame = 15;
  int hit_frame = -1;
  for (int f = 0; f < 90 && (hit_frame < 0 || f <= hit_frame + 3); ++f) {
    if (f == kick_frame) {
      w.ball.velocity_cm_s = {-100.0, 0.0};
      w.ball.kicked_by_opponent = true;
    }
    const HeadCommand h = head_command(SensingAction::kLookAtBall, pf.estimate(), field, world);
    Commands c;
    c.walk_velocity = {world.max_forward_cm_s, 0, 0};
    c.target_pan_rad = h.pan_rad;
    c.tilt_rad = h.tilt_rad;
    c.head_tracks_ball = h.tracks_ball;
    FrameResult r = step(w, world, field, c, world_rng);
    // Blind from 30 cm before the body's front: the bounce is the filter's prediction alone.
    const double ahead_cm = to_robot_frame(w.robot.pose, w.ball.position_cm).x;
    if (ahead_cm < world.grab_window_ahead_cm + 30.0) r.observation.detection_count = 0;
    if (r.opponent_ball_hit_robot && hit_frame < 0) hit_frame = f;
    pf.update(r.observation, filter_rng);
  }
  ASSERT_GE(hit_frame, 0) << "the kicked ball never met the body";
  pf.flush(filter_rng);
  const Vec2 truth = w.ball.velocity_cm_s, estimated = pf.estimate().ball_velocity_cm_s;
  // The world's bounce: relative to the body.
  EXPECT_GT(truth.x, 65.0) << "the world's ball left at " << truth.x << " cm/s";
  EXPECT_LT((estimated - truth).norm(), 10.0)
      << "after the bounce the filter has the ball at (" << estimated.x << ", " << estimated.y
      << ") cm/s, the world at (" << truth.x << ", " << truth.y << ")";
}

// A ball 60 cm ahead of the standing robot, watched, kicked at it by the opponent at frame 15;
// from the first frame after two more in which the kicked mode's share passes 0.15 the ball goes
// unseen, and the filter predicts alone for the rest of 45 frames.
struct KickAtTheBody {
  double share_when_blind = -1.0;       // the kicked mode's share when the ball went unseen
  Eigen::Vector4d kicked_when_blind{};  // its mean then (x, y, vx, vy)
  Eigen::Vector4d kicked_at_end{};      // and after the blind frames
  Vec2 world_ball_cm{}, world_ball_velocity_cm_s{};
};

KickAtTheBody kick_at_the_body(std::uint64_t world_seed, std::uint64_t filter_seed) {
  WorldParams world;
  const FilterParams fp = with_the_pose_known(world);
  const FieldGeometry field = make_field_geometry(world);
  World w;
  w.robot.pose = {-100, 0, 0};
  w.ball.position_cm = {-40, 0};
  Rng world_rng(world_seed), filter_rng(filter_seed);
  BallPoseFilter pf(world, fp, field, /*opponent_plays=*/true);
  const Detection first{ObjectId::kBall, 60.0, 0.0};
  pf.reset(w.robot.pose, &first, filter_rng);
  const int kick_frame = 15;
  KickAtTheBody k;
  for (int f = 0; f < kick_frame + 30; ++f) {
    if (f == kick_frame) {
      w.ball.velocity_cm_s = {-world.opponent_kick_speed_cm_s, 0.0};
      w.ball.kicked_by_opponent = true;
    }
    const HeadCommand h = head_command(SensingAction::kLookAtBall, pf.estimate(), field, world);
    Commands c;
    c.target_pan_rad = h.pan_rad;
    c.tilt_rad = h.tilt_rad;
    c.head_tracks_ball = h.tracks_ball;
    FrameResult r = step(w, world, field, c, world_rng);
    const bool blind =
        k.share_when_blind >= 0.0 || (f > kick_frame + 2 && pf.kicked_probability(0) > 0.15);
    if (blind) {
      r.observation.detection_count = 0;
      if (k.share_when_blind < 0.0) {
        // The last frame had a detection, so the modes are predicted up to it.
        k.share_when_blind = pf.kicked_probability(0);
        k.kicked_when_blind = pf.kicked_mode_mean(0);
      }
    }
    pf.update(r.observation, filter_rng);
  }
  pf.flush(filter_rng);
  k.kicked_at_end = pf.kicked_mode_mean(0);
  k.world_ball_cm = w.ball.position_cm;
  k.world_ball_velocity_cm_s = w.ball.velocity_cm_s;
  return k;
}

// A kick seen for a frame or two is still the less probable mode when the ball goes unseen; rolling
// at the robot, the kicked mode's ball must meet the body (and bounce off its front) in the frame
// it does. Reading only the more probable mode's (resting) velocity, the filter deferred the
// prediction and carried the kicked mode's ball through the body in one step. One seed, traced
// (the sweep below carries the claim).
TEST(BallKalmanFilter, AKickNotYetTheMoreProbableModeStillMeetsTheBody) {
  const KickAtTheBody k = kick_at_the_body(41, 42);
  std::ostringstream said;  // at the stream's default precision (an earlier test set 17 digits)
  said << "blind from a kicked share of " << k.share_when_blind << " (its ball at "
       << k.kicked_when_blind.tail<2>().norm() << " cm/s); then kicked mode at "
       << k.kicked_at_end.transpose() << ", the world's ball at " << k.world_ball_cm.x << ", "
       << k.world_ball_velocity_cm_s.x << "\n";
  std::cout << said.str();
  ASSERT_GT(k.share_when_blind, 0.0);
  ASSERT_LT(k.share_when_blind, 0.5) << "the kick was the more probable mode already";
  const WorldParams world;
  const double front_cm = -100.0 + world.grab_window_ahead_cm;
  EXPECT_GT(k.kicked_at_end(0), front_cm) << "the kicked mode's ball went through the body";
  EXPECT_GT(k.kicked_at_end(2), 0.0) << "the kicked mode's ball did not bounce off the body";
}

// The same over 200 seeds, so that no one seed carries the claim: of the trials where the kick is
// still the less probable mode when the ball goes unseen and the kicked mode's ball then heads at
// the middle of the body's front, every one must stay in front of that face. Measured at 7121706:
// 50 of 50 stay in front, 42 of them moving away; with the trigger reading only the more probable
// mode's velocity (11e7090 reverted), 12 of 49 stay in front (3 moving away) and 37 end inside or
// behind the body. The single-seed test above holds at its seed only: on 24 of 31 other seeds
// its kicked mode is the more probable one already, heads beside the body, or slows in the mode
// mixing before it arrives, so its assertions there test the seed, not the trigger.
TEST(BallKalmanFilter, AKickNotYetTheMoreProbableModeMeetsTheBodyAtEverySeed) {
  const WorldParams world;
  const double front_cm = -100.0 + world.grab_window_ahead_cm;
  const double side_cm = world.body_width_cm / 2.0 + world.ball_radius_cm;
  int aimed = 0, stayed_in_front = 0, moving_away = 0;
  for (std::uint64_t seed = 1000; seed < 1400; seed += 2) {
    const KickAtTheBody k = kick_at_the_body(seed, seed + 1);
    if (!(k.share_when_blind > 0.0 && k.share_when_blind < 0.5)) continue;
    const double vx = k.kicked_when_blind(2), vy = k.kicked_when_blind(3);
    if (!(vx < -world.max_forward_cm_s * 2.0)) continue;  // not clearly rolling at the body
    const double y_at_front =
        k.kicked_when_blind(1) + vy * (front_cm - k.kicked_when_blind(0)) / vx;
    if (std::abs(y_at_front) > side_cm / 2.0) continue;  // heading beside the body's middle
    ++aimed;
    const Eigen::Vector4d& kicked = k.kicked_at_end;
    if (kicked(0) > front_cm) {
      ++stayed_in_front;
    } else {
      ADD_FAILURE() << "seed " << seed << ": the kicked mode's ball went through the body, at ("
                    << kicked(0) << ", " << kicked(1) << ") moving " << kicked(2);
    }
    moving_away += kicked(0) > front_cm && kicked(2) > 0.0;
  }
  std::cout << "kick not yet the more probable mode, aimed at the body: " << aimed << " trials, "
            << stayed_in_front << " stayed in front, " << moving_away << " moving away\n";
  EXPECT_GE(aimed, 30) << "too few trials test the trigger";
  EXPECT_GT(2 * moving_away, aimed)
      << "the kicked mode's ball bounced off the body in only " << moving_away << " of " << aimed;
}

// With the pose unsure (the initial belief's 20° of heading), every particle holds the ball where
// the detection puts it from that particle, so the ball relative to the robot is known even though
// its field position is not: the estimate must hand on the detection, not a field-frame mean of
// the particles' balls, which lies closer to the mean pose by about exp(−σ²/2) of the range (at
// 150 cm, 141 cm: the head aimed short and a kicked ball's speed read 6 % low).
TEST(BallKalmanFilter, TheBallRelativeToTheRobotIsNotShortenedByAnUnsureHeading) {
  const WorldParams world;
  FilterParams fp;
  fp.initial_belief_sd_rad = 0.34906585;  // 20°, the default, named for the test's reader
  const FieldGeometry field = make_field_geometry(world);
  for (const bool opponent : {false, true}) {
    BallPoseFilter pf(world, fp, field, opponent);
    Rng rng(51);
    const Detection seen{ObjectId::kBall, 150.0, 0.3};
    pf.reset({-50, 20, 0.5}, &seen, rng);
    const Vec2 rel = pf.estimate().ball_relative_cm;
    EXPECT_NEAR(rel.norm(), 150.0, 0.5) << (opponent ? "with" : "without") << " the opponent";
    EXPECT_NEAR(rel.angle(), 0.3, 0.005) << (opponent ? "with" : "without") << " the opponent";
  }
}

// The at-rest mode (with the opponent): a standing robot watches a ball lying still range_cm
// ahead, from 2 s on rolling at push_speed_cm_s (0: it stays) across the line of sight. Returns the
// estimated speed and the particles' mean at-rest share after each frame.
struct RestAndPush {
  std::vector<double> speed_cm_s, rest_share;
  double position_error_cm = 0.0;  // at the end
};
RestAndPush watch_rest_then_push(std::uint64_t seed, double push_speed_cm_s, double range_cm,
                                 const FilterParams& fp = {}) {
  WorldParams world;
  world.false_positive_probability = 0.0;
  const FieldGeometry field = make_field_geometry(world);
  World w;
  w.robot.pose = {-100, 0, 0};
  w.ball.position_cm = {-100 + range_cm, 0};
  Rng world_rng(seed), filter_rng(seed + 1);
  BallPoseFilter pf(world, fp, field, /*opponent_plays=*/true);
  const Detection first{ObjectId::kBall, range_cm, 0.0};
  pf.reset(w.robot.pose, &first, filter_rng);
  pf.set_kick_possible(false);  // no opponent near: the ball rests or rolls
  RestAndPush out;
  for (int frame = 0; frame < 150; ++frame) {
    if (frame == 60) w.ball.velocity_cm_s = {0.0, push_speed_cm_s};
    const HeadCommand h = head_command(SensingAction::kLookAtBall, pf.estimate(), field, world);
    Commands c;
    c.target_pan_rad = h.pan_rad;
    c.tilt_rad = h.tilt_rad;
    c.head_tracks_ball = h.tracks_ball;
    const FrameResult r = step(w, world, field, c, world_rng);
    pf.update(r.observation, filter_rng);
    pf.flush(filter_rng);
    double share = 0.0;
    for (int i = 0; i < pf.particle_count(); ++i)
      share += pf.particle_weight(i) * pf.at_rest_probability(i);
    out.speed_cm_s.push_back(pf.estimate().ball_velocity_cm_s.norm());
    out.rest_share.push_back(share);
  }
  out.position_error_cm = (pf.estimate().ball_cm - w.ball.position_cm).norm();
  return out;
}

// Measured over seeds 1-20, no kick expected: from 1 s of watching on, the estimate of a ball
// lying still 50 cm ahead reads exactly 0 cm/s in 2,326 of the 2,400 frames (96.9 %; the rest are
// single noisy detections the rolling mode takes up for a frame or two), the mean at-rest share
// 0.80. Without the at-rest mode a frame read 0 only by chance: the rolling mode fitted the
// detections' noise with an apparent velocity (sd 6.6-8 cm/s, docs/kick-far-2026-12-24.md), and
// took part of a kick's first steps for it.
TEST(BallModes, ABallLyingStillReadsExactlyZeroSpeed) {
  int frames = 0, still_frames = 0;
  double share = 0.0;
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    const RestAndPush r = watch_rest_then_push(seed, 0.0, 50.0);
    for (int frame = 30; frame < 150; ++frame) {
      ++frames;
      still_frames += r.speed_cm_s[frame] == 0.0;
      share += r.rest_share[frame];
    }
  }
  std::cout << "a ball lying still read exactly 0 cm/s in " << still_frames << " of " << frames
            << " frames, mean at-rest share " << share / frames << "\n";
  EXPECT_GE(10 * still_frames, 9 * frames) << still_frames << " of " << frames;
  EXPECT_GT(share / frames, 0.5);
}

// Measured over seeds 1-20, no kick expected: a ball at rest for 2 s 50 cm ahead, then set rolling
// at 30 cm/s (our fastest push) across the line of sight, is read as moving (its at-rest share
// under 0.5, its speed over 15 cm/s) within 15 frames at most at the default push rate (0.5 /s),
// within 20 at the configuration's floor (0.05 /s; at 0.01 /s 2 of the 20 seeds never were, at
// 0.001 /s 7), and its position 3 s on is within 11 cm. Asserted: within 1 s, and within two
// diameters. The at-rest mode is no trap: a push takes the ball out of it.
TEST(BallModes, APushedBallLeavesTheAtRestMode) {
  const double two_diameters_cm = 4.0 * WorldParams{}.ball_radius_cm;
  FilterParams floor;
  floor.ball_rest_push_rate_per_s = 0.05;  // filter_params.hpp's lower bound
  for (const FilterParams& fp : {FilterParams{}, floor}) {
    SCOPED_TRACE(fp.ball_rest_push_rate_per_s);
    int latest = 0;
    double worst_error_cm = 0.0;
    for (std::uint64_t seed = 1; seed <= 20; ++seed) {
      const RestAndPush r = watch_rest_then_push(seed, 30.0, 50.0, fp);
      int first_moving = -1;
      for (int frame = 60; frame < 150 && first_moving < 0; ++frame)
        if (r.rest_share[frame] < 0.5 && r.speed_cm_s[frame] > 15.0) first_moving = frame;
      EXPECT_GE(first_moving, 60) << "seed " << seed << ": never read as moving";
      EXPECT_LE(first_moving, 90) << "seed " << seed;
      EXPECT_LT(r.position_error_cm, two_diameters_cm) << "seed " << seed;
      latest = std::max(latest, first_moving - 60);
      worst_error_cm = std::max(worst_error_cm, r.position_error_cm);
    }
    std::cout << "push rate " << fp.ball_rest_push_rate_per_s
              << " /s: a pushed ball read as moving within " << latest
              << " frames at most; position error at 3 s at most " << worst_error_cm << " cm\n";
  }
}

TEST(BallKalmanFilter, FourParticlesAtATimeGiveTheBitsOfTwoAtATime) {
  // 203 particles: AVX quads, then a pair and a single one; SSE2 pairs and a single one. All three
  // modes run (an opponent may kick), so the predictions, the three innovations and corrections
  // and the mode mixing are compared, particle by particle, after every frame.
  WorldParams world;
  FilterParams params;
  params.particle_count = 203;
  const FieldGeometry field = make_field_geometry(world);
  BallPoseFilter wide(world, params, field, true), narrow(world, params, field, true);
  narrow.set_avx_lanes(false);
  ASSERT_FALSE(narrow.avx_lanes());
  if (!wide.avx_lanes()) GTEST_SKIP() << "no AVX lanes here (build or CPU): nothing to compare";
  World w;
  w.robot.pose = {-100, -40, 0.3};
  w.ball.position_cm = {60, 30};
  Rng world_rng(5), wide_rng(6), narrow_rng(6);
  wide.reset(w.robot.pose, nullptr, wide_rng);
  narrow.reset(w.robot.pose, nullptr, narrow_rng);
  int ball_frames = 0;
  for (int frame = 0; frame < 150; ++frame) {
    const HeadCommand h = head_command(SensingAction::kLookAtBall, wide.estimate(), field, world);
    Commands c;
    c.walk_velocity = {15, 0, 0.25};
    c.target_pan_rad = h.pan_rad;
    c.tilt_rad = h.tilt_rad;
    c.head_tracks_ball = h.tracks_ball;
    const FrameResult r = step(w, world, field, c, world_rng);
    wide.update(r.observation, wide_rng);
    narrow.update(r.observation, narrow_rng);
    wide.flush(wide_rng);
    narrow.flush(narrow_rng);
    for (int k = 0; k < r.observation.detection_count; ++k)
      ball_frames += r.observation.detections[k].object == ObjectId::kBall;
    for (int i = 0; i < params.particle_count; ++i) {
      const Pose a = wide.particle_pose(i), b = narrow.particle_pose(i);
      ASSERT_TRUE(a.x_cm == b.x_cm && a.y_cm == b.y_cm && a.theta_rad == b.theta_rad)
          << "frame " << frame << ", particle " << i;
      ASSERT_EQ(wide.particle_weight(i), narrow.particle_weight(i)) << "frame " << frame;
      ASSERT_EQ(wide.kicked_probability(i), narrow.kicked_probability(i)) << "frame " << frame;
      ASSERT_EQ(wide.at_rest_probability(i), narrow.at_rest_probability(i)) << "frame " << frame;
      ASSERT_TRUE(wide.ball_mean(i) == narrow.ball_mean(i)) << "frame " << frame << ", " << i;
      ASSERT_TRUE(wide.ball_cov(i) == narrow.ball_cov(i)) << "frame " << frame << ", " << i;
    }
  }
  EXPECT_GT(ball_frames, 30);
}

}  // namespace
}  // namespace activesense
