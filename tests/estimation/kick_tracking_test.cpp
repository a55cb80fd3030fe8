// The physics premise of the paper's opponent scenario, checked on the filter, head and world
// alone: a ball kicked at the opponent's speed from 40–150 cm is kept when the camera is on it at
// the kick, and lost far more often when a landmark is looked at during the kick; the estimated
// ball speed v_b shows a watched kick within a few frames. The kicker stands in the world (its
// body hides and blocks what lies behind it) and the filter expects kicks only while the
// episode's own bound says the opponent may be at the ball (estimation/opponent_view). Paired
// trials: both conditions run on the same seeded starts and kicks.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <iostream>
#include <vector>

#include "control/controllers.hpp"
#include "episode/episode_params.hpp"
#include "estimation/filter.hpp"
#include "estimation/opponent_view.hpp"

namespace activesense {
namespace {

struct Trial {
  bool seen_every_window = true;     // the ball detected in each 0.5 s of the 2 s after the kick
  double mean_error_cm = 0.0;        // estimate vs truth over those 2 s, in the robot's frame
  bool within_at_every_mark = true;  // ... and within two diameters at each 0.5 s mark
  // The first mark that is not (1–4: 0.5–2 s after the kick; 0: none): how far the estimate
  // trails the ball along its path there (negative: behind it) and how far the ball is.
  int first_off_mark = 0;
  double off_along_path_cm = 0.0;
  double off_range_cm = 0.0;
  bool lost = false;        // the episode's blind-look rule fired within 4 s of the kick
  bool speed_seen = false;  // v_b > 100 cm/s within 5 frames of the kick
  // The same for an ideal observer of the same detections (IdealKickObserver): kick time known.
  bool ideal_speed_seen = false;
  int detections_in_five_frames = 0;    // of the ball, in the 5 frames from the kick
  bool kick_ruled_out_at_kick = false;  // the kick bound kept the kicked mode out at the kick
  // Frames before the kick that saw the ball and the kicker, and of them those that measured the
  // two over 40 cm apart (they stand 17 cm apart; the old bound's threshold, see the v_b test).
  int both_seen_before = 0, read_over_40cm_before = 0;
  // The ball's distance from the robot when the two conditions part (the landmark look begins,
  // 0–0.5 s before the kick; the robot walks at most 12 cm meanwhile).
  double kick_range_cm = 0.0;
  bool hit_our_robot = false;     // the kicked ball met our body within the 2 s
  bool hidden_by_kicker = false;  // the kicker's body hid it in a look within the 2 s
};

// An ideal observer of a watched kick, the bound on what any filter can read from the trial's
// own detections: it knows the robot's true pose, that the ball lay still until the kick and when
// the kick came (frame 0, the filter does not), and weighs two hypotheses on the detections in
// the field frame with the world's noise model — at rest where the detections of the second
// before put it, or kicked then with the filter's kick velocity prior (σ 150 cm/s per axis) and
// prior odds of one frame's kick (1 − e^(−1/30) against the rest, the filter's rate). It "sees"
// the kick at a frame where the kick is the more probable hypothesis and its velocity's posterior
// mean exceeds 100 cm/s: the test's reading of v_b, which follows the more probable mode.
class IdealKickObserver {
 public:
  // A detection at rest, before the kick.
  void at_rest(Vec2 z_cm, const Eigen::Matrix2d& R) {
    const Eigen::Matrix2d info = R.inverse();
    rest_info_ += info;
    rest_info_z_ += info * Eigen::Vector2d(z_cm.x, z_cm.y);
  }
  // A detection `frame` frames after the kick (1: the kick's own frame); returns whether the
  // kick is seen with the detections so far.
  bool after_kick(int frame, Vec2 z_cm, const Eigen::Matrix2d& R, double dt_s) {
    after_.push_back({frame * dt_s, Eigen::Vector2d(z_cm.x, z_cm.y), R});
    if (rest_info_.determinant() <= 0.0) return false;  // never seen at rest
    const double rest = log_evidence(0.0);
    const double kicked = log_evidence(kKickVelocitySdCmS * kKickVelocitySdCmS);  // sets velocity_
    const double odds = (1.0 - std::exp(-dt_s * kKickRatePerS)) * std::exp(kicked - rest);
    return odds > 1.0 && velocity_.norm() > 100.0;
  }

 private:
  static constexpr double kKickVelocitySdCmS = 150.0;  // FilterParams' defaults
  static constexpr double kKickRatePerS = 1.0;
  struct After {
    double t_s;
    Eigen::Vector2d z;
    Eigen::Matrix2d R;
  };
  // The log marginal likelihood of the detections after the kick (up to a constant shared by both
  // hypotheses) for z = p0 + v t + noise, p0 from the detections at rest, v ~ N(0, var I).
  double log_evidence(double velocity_var) {
    const int m = static_cast<int>(after_.size());
    const Eigen::Matrix2d P0 = rest_info_.inverse();
    Eigen::Matrix4d S0 = Eigen::Matrix4d::Zero();
    S0.topLeftCorner<2, 2>() = P0;
    S0(2, 2) = S0(3, 3) = velocity_var;
    Eigen::Vector4d mu = Eigen::Vector4d::Zero();
    mu.head<2>() = P0 * rest_info_z_;
    Eigen::MatrixXd H = Eigen::MatrixXd::Zero(2 * m, 4);
    Eigen::VectorXd e(2 * m);
    Eigen::MatrixXd S = Eigen::MatrixXd::Zero(2 * m, 2 * m);
    for (int j = 0; j < m; ++j) {
      H.block<2, 2>(2 * j, 0).setIdentity();
      H.block<2, 2>(2 * j, 2) = Eigen::Matrix2d::Identity() * after_[j].t_s;
      S.block<2, 2>(2 * j, 2 * j) = after_[j].R;
    }
    for (int j = 0; j < m; ++j) e.segment<2>(2 * j) = after_[j].z - mu.head<2>();
    S += H * S0 * H.transpose();
    const Eigen::LDLT<Eigen::MatrixXd> ldlt(S);
    const Eigen::VectorXd solved = ldlt.solve(e);
    velocity_ = (S0 * H.transpose() * solved).tail<2>();
    return -0.5 * e.dot(solved) - 0.5 * ldlt.vectorD().array().log().sum();
  }

  Eigen::Matrix2d rest_info_ = Eigen::Matrix2d::Zero();
  Eigen::Vector2d rest_info_z_ = Eigen::Vector2d::Zero();
  std::vector<After> after_;
  Eigen::Vector2d velocity_ = Eigen::Vector2d::Zero();
};

// A ball detection in the field frame by the robot's true pose, with its noise covariance there.
Vec2 detection_in_field(const Pose& robot, const Detection& d, const WorldParams& wp,
                        Eigen::Matrix2d& R) {
  const double a = robot.theta_rad + d.bearing_rad;
  Eigen::Matrix2d rot;
  rot << std::cos(a), -std::sin(a), std::sin(a), std::cos(a);
  const double range_var = wp.ball_range_variance_cm2 + wp.ball_range_variance_per_cm * d.range_cm;
  const double across_sd = d.range_cm * wp.ball_bearing_sd_rad;
  R = rot * Eigen::Vector2d(range_var, across_sd * across_sd).asDiagonal() * rot.transpose();
  return to_field_frame(robot, unit(d.bearing_rad) * d.range_cm);
}

// One trial: the robot starts in its own half facing the target goal with the ball 40–150 cm ahead
// and walks to it as in an episode (it never grabs); after 1 s of watching, the opponent, standing
// with its nose at the ball, kicks it at 180 cm/s in a uniformly random direction (a direction
// that would put the kicker's body within reach of our robot's is drawn again). With `watch`, the
// head stays on the ball; else the decision that contains the kick looks at the target goal (it
// began 0–0.5 s before the kick), and every later one at the ball.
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
  // Started farther than the kick's range: the robot walks up to 25 cm closer before the kick, and
  // a trial counts only if the ball is 40–150 cm away at the kick (Counts).
  const double range_cm = setup.uniform(40.0, 180.0);
  const double bearing_rad = setup.uniform(-0.6, 0.6);
  w.ball.position_cm = to_field_frame(w.robot.pose, unit(bearing_rad) * range_cm);
  double kick_direction_rad = 0.0;
  const double kicker_behind_ball_cm = wp.grab_window_ahead_cm + wp.opponent_reach_cm / 2.0;
  Vec2 kicker;
  do {
    kick_direction_rad = setup.uniform(-kPi, kPi);
    kicker = w.ball.position_cm - unit(kick_direction_rad) * kicker_behind_ball_cm;
  } while ((kicker - w.robot.pose.position()).norm() < wp.robots_contact_distance_cm() + 10.0);
  w.opponent.present = true;
  w.opponent.has_kicked = true;  // it stands still; the test kicks for it at the kick frame
  w.opponent.pose = {kicker.x, kicker.y, kick_direction_rad};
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
  const double cap_cm = ep.opponent_distance_cap_cm;
  OpponentView view = initial_opponent_view(cap_cm);

  Trial t;
  IdealKickObserver ideal;
  double error_sum_cm = 0.0;
  int blind_run = 0;
  bool seen_in_window = false, seen_in_decision = false, hidden_in_decision = false;
  SensingAction decision_action = SensingAction::kLookAtBall;
  // Both conditions judge the same span: decisions that end by 4 s after the kick (the last check
  // runs at kick_frame + after_frames, before that frame is stepped). Watching, decisions start at
  // the kick; with the landmark, at look_away_from (0–0.5 s earlier), so its horizon is the same or
  // up to 0.5 s shorter, never longer.
  for (int f = 0; f <= kick_frame + after_frames; ++f) {
    if (f == look_away_from)  // the same in both conditions: they differ only from here on
      t.kick_range_cm = (w.ball.position_cm - w.robot.pose.position()).norm();
    // Decisions of 0.5 s: with a landmark look, one starts at look_away_from.
    const int since = f - look_away_from;
    if (!watch && since >= 0 && since % frames_per_decision == 0) {
      if (f > kick_frame) {
        const bool blind = decision_action == SensingAction::kLookAtBall && !seen_in_decision &&
                           !hidden_in_decision;
        blind_run = blind ? blind_run + 1 : 0;
        if (blind_run >= ep.lost_ball_after_blind_looks) t.lost = true;
      }
      decision_action = since == 0 ? SensingAction::kLookAtTargetGoal : SensingAction::kLookAtBall;
      seen_in_decision = hidden_in_decision = false;
    }
    if (watch && f >= kick_frame && (f - kick_frame) % frames_per_decision == 0) {
      if (f > kick_frame) {
        blind_run = seen_in_decision || hidden_in_decision ? 0 : blind_run + 1;
        if (blind_run >= ep.lost_ball_after_blind_looks) t.lost = true;
      }
      seen_in_decision = hidden_in_decision = false;  // the first decision starts at the kick
    }
    if (f == kick_frame + after_frames) break;  // the last checks are made
    if (f == kick_frame) {  // as the world's opponent kicks (sim/world.cpp, move_opponent)
      w.ball.velocity_cm_s = unit(kick_direction_rad) * wp.opponent_kick_speed_cm_s;
      w.ball.kicked_by_opponent = true;
      w.ball.leaving_opponent = true;
    }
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
    pf.set_kick_possible(kick_possible(view, fp));
    if (f == kick_frame) t.kick_ruled_out_at_kick = !kick_possible(view, fp);
    pf.update(r.observation, filter_rng);
    update_opponent_view(view, r.observation, action == SensingAction::kLookAtBall,
                         pf.estimate().ball_relative_cm, wp, cap_cm);
    const Detection* true_ball = nullptr;  // the world detects the real ball at most once a frame
    for (int k = 0; k < r.observation.detection_count; ++k) {
      const Detection& d = r.observation.detections[k];
      if (d.object == ObjectId::kBall && !d.false_positive) true_ball = &d;
    }
    const bool seen = true_ball != nullptr;
    seen_in_decision |= seen;
    hidden_in_decision |= r.observation.ball_hidden_by_opponent;
    Eigen::Matrix2d R;
    if (f < kick_frame && true_ball) {
      for (int k = 0; k < r.observation.detection_count; ++k) {
        const Detection& d = r.observation.detections[k];
        if (d.object != ObjectId::kOpponent) continue;
        ++t.both_seen_before;
        t.read_over_40cm_before +=
            (unit(d.bearing_rad) * d.range_cm - unit(true_ball->bearing_rad) * true_ball->range_cm)
                .norm() > 40.0;
      }
    }
    if (f < kick_frame) {
      if (true_ball) ideal.at_rest(detection_in_field(w.robot.pose, *true_ball, wp, R), R);
      continue;
    }
    const int after = f - kick_frame + 1;  // frames since the kick, this one included
    if (after <= 5 && pf.estimate().ball_velocity_cm_s.norm() > 100.0) t.speed_seen = true;
    if (after <= 5 && true_ball) ++t.detections_in_five_frames;
    if (after <= 5 && true_ball &&
        ideal.after_kick(after, detection_in_field(w.robot.pose, *true_ball, wp, R), R,
                         wp.frame_dt_s()))
      t.ideal_speed_seen = true;
    seen_in_window |= seen;
    if (after > two_seconds) continue;
    t.hit_our_robot |= r.opponent_ball_hit_robot;
    t.hidden_by_kicker |= r.observation.ball_hidden_by_opponent;
    // In the robot's frame: where the ball is relative to the robot is what tracking needs; the
    // field-frame error adds the pose's drift while no landmark is looked at.
    const double err_cm =
        (pf.estimate().ball_relative_cm - to_robot_frame(w.robot.pose, w.ball.position_cm)).norm();
    error_sum_cm += err_cm;
    if (after % frames_per_decision == 0) {
      t.seen_every_window &= seen_in_window;
      t.within_at_every_mark &= err_cm <= two_diameters_cm;
      if (err_cm > two_diameters_cm && t.first_off_mark == 0) {
        t.first_off_mark = after / frames_per_decision;
        const double speed = w.ball.velocity_cm_s.norm();
        const Vec2 off = pf.estimate().ball_cm - w.ball.position_cm;
        if (speed > 0.0)
          t.off_along_path_cm =
              (off.x * w.ball.velocity_cm_s.x + off.y * w.ball.velocity_cm_s.y) / speed;
        t.off_range_cm = (w.ball.position_cm - w.robot.pose.position()).norm();
      }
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
  int lost_watching = 0, lost_landmark = 0;
  int near = 0, speed_seen_near = 0;            // kicks from 40–95 cm
  int far = 0, speed_seen_far = 0;              // kicks from 95–150 cm
  int ideal_seen_near = 0, ideal_seen_far = 0;  // by the ideal observer
  int far_detections = 0;         // of the ball in the 5 frames from the kick, over the far trials
  int far_ruled_out_at_kick = 0;  // far trials whose kick bound kept the kicked mode out then
  int both_seen_before = 0, read_over_40cm_before = 0;  // over all watched trials
  int hit_our_robot = 0, kept_of_hit = 0, hidden_by_kicker = 0, kept_of_hidden = 0;
  // Seen in every 0.5 s but off by more than two diameters at some mark: at which mark first,
  // and of those, how many trail the ball by more than a diameter or have it beyond 150 cm.
  int off_though_seen = 0, off_at_mark[5] = {}, off_trailing = 0, off_beyond_150cm = 0;
};

class KickTracking : public ::testing::Test {
 protected:
  // 200 paired trials with the ball 40–150 cm away when the conditions part, just before the kick
  // (a start that walks closer or stays farther is skipped: the kick's range is the issue's, not
  // the start's; read before the conditions differ, so the selection cannot favour either),
  // shared by the three tests (about 3 s of CPU).
  static void SetUpTestSuite() {
    const double two_diameters_cm = 4.0 * WorldParams{}.ball_radius_cm;
    counts_ = Counts{};
    const auto in_range = [](const Trial& t) {
      return t.kick_range_cm >= 40.0 && t.kick_range_cm <= 150.0;
    };
    for (int i = 0; counts_.trials < 200; ++i) {
      const std::uint64_t seed = 77000 + 10 * static_cast<std::uint64_t>(i);
      const Trial watched = run_trial(seed, true);
      const Trial away = run_trial(seed, false);
      if (!in_range(watched)) continue;  // the same range as `away`'s (Trial::kick_range_cm)
      Counts& c = counts_;
      const bool kept = watched.seen_every_window && watched.mean_error_cm <= two_diameters_cm;
      ++c.trials;
      c.seen += watched.seen_every_window;
      c.kept += kept;
      c.within_at_marks += watched.seen_every_window && watched.within_at_every_mark;
      if (watched.seen_every_window && !watched.within_at_every_mark) {
        ++c.off_though_seen;
        ++c.off_at_mark[watched.first_off_mark];
        c.off_trailing += watched.off_along_path_cm < -2.0 * WorldParams{}.ball_radius_cm;
        c.off_beyond_150cm += watched.off_range_cm > 150.0;
      }
      c.lost_watching += watched.lost;
      c.lost_landmark += away.lost;
      if (watched.kick_range_cm < 95.0) {
        ++c.near;
        c.speed_seen_near += watched.speed_seen;
        c.ideal_seen_near += watched.ideal_speed_seen;
      } else {
        ++c.far;
        c.speed_seen_far += watched.speed_seen;
        c.ideal_seen_far += watched.ideal_speed_seen;
        c.far_detections += watched.detections_in_five_frames;
        c.far_ruled_out_at_kick += watched.kick_ruled_out_at_kick;
      }
      c.both_seen_before += watched.both_seen_before;
      c.read_over_40cm_before += watched.read_over_40cm_before;
      c.hit_our_robot += watched.hit_our_robot;
      c.kept_of_hit += watched.hit_our_robot && kept;
      c.hidden_by_kicker += watched.hidden_by_kicker;
      c.kept_of_hidden += watched.hidden_by_kicker && kept;
    }
  }
  static Counts counts_;
};
Counts KickTracking::counts_;

// Measured at the defaults (200 trials): kept 146, seen 151. Most of the rest are kicks the
// kicker's own body hid (48 trials, 15 of them kept: the ball rolls on behind it, unseen) or that
// met our robot (23, 16 kept). The stricter reading — within two diameters at every 0.5 s mark
// as well — holds in 114, asserted a majority (102 before the estimate averaged the ball in each
// particle's frame, see docs/filter-lows-2026-12-24.md, and 117 before the kick bound allowed for
// the detections' noise, docs/kick-far-2026-12-24.md; a binomial sd is 7 trials). Of the 86
// others, 49 are not seen in every 0.5 s (the kicker's body, our body); 37 are seen but off at a
// mark: first at 0.5 s in 16 (the estimate still trailing the kick), and with the ball beyond 150
// cm in 27 — the kicked ball outruns the walking robot.
TEST_F(KickTracking, AWatchedKickedBallIsSeenEveryHalfSecondWithItsMeanErrorWithinTwoDiameters) {
  const Counts& c = counts_;
  std::cout << "watched kick: seen in every 0.5 s for 2 s and mean error within 16.8 cm in "
            << c.kept << " of " << c.trials << " (seen " << c.seen
            << "; within 16.8 cm at every 0.5 s mark too: " << c.within_at_marks
            << "); hidden by the kicker's body " << c.hidden_by_kicker << " (kept "
            << c.kept_of_hidden << "), met our robot " << c.hit_our_robot << " (kept "
            << c.kept_of_hit << ")\n"
            << "seen in every 0.5 s but off by more than 16.8 cm at a mark: " << c.off_though_seen
            << "; first off at 0.5 / 1 / 1.5 / 2 s: " << c.off_at_mark[1] << " / "
            << c.off_at_mark[2] << " / " << c.off_at_mark[3] << " / " << c.off_at_mark[4]
            << "; there the estimate trails the ball by more than a diameter in " << c.off_trailing
            << ", the ball is beyond 150 cm in " << c.off_beyond_150cm << "\n";
  EXPECT_GT(c.kept, c.trials * 6 / 10) << c.kept << " of " << c.trials;
  EXPECT_GT(2 * c.within_at_marks, c.trials)
      << "within 16.8 cm at every 0.5 s mark in " << c.within_at_marks << " of " << c.trials;
}

// Measured: lost 19 watching vs 61 looking at the target goal, of 200 (3.2 times), both judged on
// the decisions that end within 4 s of the kick.
TEST_F(KickTracking, WatchingAtTheKickAtLeastHalvesTheLostRate) {
  const Counts& c = counts_;
  std::cout << "lost within 4 s of the kick: watching " << c.lost_watching
            << ", looking at the target goal " << c.lost_landmark << " of " << c.trials << "\n";
  EXPECT_GT(c.lost_landmark, 0);
  EXPECT_LE(2 * c.lost_watching, c.lost_landmark)
      << "watching " << c.lost_watching << " vs landmark " << c.lost_landmark;
}

// Measured: 55 of 88 kicks from 40–95 cm, 43 of 112 from 95–150 cm (51 and 36 until the kick
// bound allowed for the detections' noise, docs/kick-far-2026-12-24.md). Far off a majority is out
// of reach of any filter of these detections with this kick prior (1 /s, σ 150 cm/s; a higher
// rate sees more and stirs a resting ball more, docs/simulator.md): an ideal observer of the same
// detections that knows when the kick came and that the ball lay still before (IdealKickObserver)
// sees 62 of 88 and 50 of 112 — at 1.2 m a detection is off by 11 cm (sd) along and across, a third
// of the frames after a kick bring none (359 of 560 far frames detected), and five frames of a 180
// cm/s kick (6 cm a frame) seldom outweigh the prior odds of a kick in one frame (3 %). Asserted: a
// majority near, and in both ranges at least four fifths of what the ideal observer sees (until the
// bound was fixed the far count was 0.72 of it: the measured opponent, 25 cm sd in range, was read
// as over 40 cm from the ball it stood at in 26 % of the frames before the kick, which shut off the
// kicked mode at the kick in 25 of the 112 far trials).
TEST_F(KickTracking,
       TheEstimatedSpeedShowsAWatchedKickWithinFiveFramesFromUpTo95cmAndNearTheIdeal) {
  const Counts& c = counts_;
  std::cout << "v_b > 100 cm/s within 5 frames of a watched kick: " << c.speed_seen_near << " of "
            << c.near << " from 40-95 cm, " << c.speed_seen_far << " of " << c.far
            << " from 95-150 cm; by an ideal observer of the same detections (kick time known): "
            << c.ideal_seen_near << " and " << c.ideal_seen_far
            << "; the far trials' ball detected in " << c.far_detections << " of their "
            << 5 * c.far << " first five frames\n"
            << "kicks ruled out by the kick bound at the kick: " << c.far_ruled_out_at_kick
            << " of the far trials; before the kick, the ball and the kicker (17 cm apart) read "
               "over 40 cm apart in "
            << c.read_over_40cm_before << " of " << c.both_seen_before << " frames that saw both\n";
  EXPECT_GT(2 * c.speed_seen_near, c.near) << c.speed_seen_near << " of " << c.near;
  EXPECT_GE(5 * c.speed_seen_near, 4 * c.ideal_seen_near)
      << c.speed_seen_near << " vs the ideal's " << c.ideal_seen_near;
  EXPECT_GE(5 * c.speed_seen_far, 4 * c.ideal_seen_far)
      << c.speed_seen_far << " vs the ideal's " << c.ideal_seen_far;
}

}  // namespace
}  // namespace activesense
