// kick_trace: frame by frame around a watched opponent kick from 95–150 cm, what the ball filter
// makes of it next to an ideal observer of the same detections (docs/kick-far-2026-12-24.md). The
// trials are tests/estimation/kick_tracking_test.cpp's watched ones (same seeds and setup; a trial
// counts by its range at the kick). Prints the first three far trials frame by frame, then over
// all far trials of the first 400: how often v_b showed the kick within 5 frames, how often the
// kick bound had the kicked mode shut, and the median kicked share at frame 5, filter vs ideal.
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <vector>

#include "control/controllers.hpp"
#include "episode/episode_params.hpp"
#include "estimation/filter.hpp"
#include "estimation/opponent_view.hpp"

namespace activesense {
namespace {

struct FrameLog {
  bool detected = false;
  Vec2 z_cm;          // the ball detection in the field frame by the true pose
  Eigen::Matrix2d R;  // its noise there
  bool kick_possible = false;
  double at_least_cm = 0.0;
  double kicked_share = 0.0;       // weighted mean over particles
  double kicked_majority = 0.0;    // weight of the particles whose kicked share exceeds 0.5
  double kicked_speed_cm_s = 0.0;  // weighted mean speed of the kicked mode's mean
  double v_b = 0.0;
};

struct KickRun {
  double range_at_kick_cm = 0.0;
  double kick_direction_rad = 0.0;
  std::vector<FrameLog> frames;  // [0]: the frame before the kick; [k]: k frames from it
  Eigen::Matrix2d rest_info = Eigen::Matrix2d::Zero();  // the detections before the kick
  Eigen::Vector2d rest_info_z = Eigen::Vector2d::Zero();
};

Eigen::Matrix2d detection_noise(const Pose& robot, const Detection& d, const WorldParams& wp) {
  const double a = robot.theta_rad + d.bearing_rad;
  Eigen::Matrix2d rot;
  rot << std::cos(a), -std::sin(a), std::sin(a), std::cos(a);
  const double range_var = wp.ball_range_variance_cm2 + wp.ball_range_variance_per_cm * d.range_cm;
  const double across_sd = d.range_cm * wp.ball_bearing_sd_rad;
  return rot * Eigen::Vector2d(range_var, across_sd * across_sd).asDiagonal() * rot.transpose();
}

// The premise test's trial, watched, up to 5 frames after the kick.
KickRun run(std::uint64_t seed) {
  const WorldParams wp;
  const FilterParams fp;
  const EpisodeParams ep;
  const FieldGeometry field = make_field_geometry(wp);
  Rng setup(seed), world_rng(seed + 1), filter_rng(seed + 2);
  World w;
  w.robot.pose.x_cm = setup.uniform(-150.0, 0.0);
  w.robot.pose.y_cm = setup.uniform(-80.0, 80.0);
  w.robot.pose.theta_rad = (field.target_goal_centre_cm() - w.robot.pose.position()).angle();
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
  w.opponent.has_kicked = true;
  w.opponent.pose = {kicker.x, kicker.y, kick_direction_rad};
  (void)setup.uniform(0.0, 0.5);  // the test's landmark lead, drawn to keep its streams
  const int kick_frame = static_cast<int>(wp.frame_rate_hz);
  const ControlParams cp;
  MotionController motion(wp, cp, field);
  motion.reset();
  BallPoseFilter pf(wp, fp, field, /*opponent_plays=*/true);
  const Detection first{ObjectId::kBall, range_cm, bearing_rad};
  pf.reset(w.robot.pose, &first, filter_rng);
  OpponentView view = initial_opponent_view(ep.opponent_distance_cap_cm);
  KickRun res;
  res.kick_direction_rad = kick_direction_rad;
  for (int f = 0; f <= kick_frame + 5; ++f) {
    if (f == kick_frame) {
      res.range_at_kick_cm = (w.ball.position_cm - w.robot.pose.position()).norm();
      w.ball.velocity_cm_s = unit(kick_direction_rad) * wp.opponent_kick_speed_cm_s;
      w.ball.kicked_by_opponent = true;
      w.ball.leaving_opponent = true;
    }
    const HeadCommand head = pace_head(
        head_command(SensingAction::kLookAtBall, pf.estimate(), field, wp), w.robot.pan_rad, wp);
    Commands c;
    c.target_pan_rad = head.pan_rad;
    c.tilt_rad = head.tilt_rad;
    c.head_tracks_ball = head.tracks_ball;
    motion.command(pf.estimate(), c);
    c.request = MotionRequest::kNone;
    const FrameResult r = step(w, wp, field, c, world_rng);
    FrameLog L;
    L.kick_possible = kick_possible(view, fp);
    L.at_least_cm = view.at_least_cm;
    pf.set_kick_possible(L.kick_possible);
    pf.update(r.observation, filter_rng);
    update_opponent_view(view, r.observation, true, pf.estimate().ball_relative_cm, wp,
                         ep.opponent_distance_cap_cm);
    const Detection* ball = nullptr;
    for (int k = 0; k < r.observation.detection_count; ++k) {
      const Detection& d = r.observation.detections[k];
      if (d.object == ObjectId::kBall && !d.false_positive) ball = &d;
    }
    if (ball) {
      L.detected = true;
      L.z_cm = to_field_frame(w.robot.pose, unit(ball->bearing_rad) * ball->range_cm);
      L.R = detection_noise(w.robot.pose, *ball, wp);
      if (f < kick_frame) {
        const Eigen::Matrix2d info = L.R.inverse();
        res.rest_info += info;
        res.rest_info_z += info * Eigen::Vector2d(L.z_cm.x, L.z_cm.y);
      }
    }
    if (f < kick_frame - 1) continue;
    for (int i = 0; i < pf.particle_count(); ++i) {
      const double wi = pf.particle_weight(i), p = pf.kicked_probability(i);
      const Eigen::Vector4d m = pf.kicked_mode_mean(i);
      L.kicked_share += wi * p;
      L.kicked_majority += p > 0.5 ? wi : 0.0;
      L.kicked_speed_cm_s += wi * std::hypot(m(2), m(3));
    }
    L.v_b = pf.estimate().ball_velocity_cm_s.norm();
    res.frames.push_back(L);
  }
  return res;
}

// The ideal observer of tests/estimation/kick_tracking_test.cpp (IdealKickObserver) on frames
// 1..upto: the kicked share (posterior probability of "kicked at frame 0" against "at rest", prior
// odds 1 − e^(−1/30)) and the posterior mean velocity.
void ideal(const KickRun& r, int upto, double& share, Eigen::Vector2d& velocity) {
  share = 1.0 - std::exp(-1.0 / 30.0);
  velocity.setZero();
  std::vector<int> ks;
  for (int k = 1; k <= upto; ++k)
    if (r.frames[k].detected) ks.push_back(k);
  if (ks.empty() || r.rest_info.determinant() <= 0.0) return;
  const int m = static_cast<int>(ks.size());
  const Eigen::Matrix2d P0 = r.rest_info.inverse();
  Eigen::Vector4d mu = Eigen::Vector4d::Zero();
  mu.head<2>() = P0 * r.rest_info_z;
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(2 * m, 4), R = Eigen::MatrixXd::Zero(2 * m, 2 * m);
  Eigen::VectorXd e(2 * m);
  for (int j = 0; j < m; ++j) {
    const FrameLog& L = r.frames[ks[j]];
    H.block<2, 2>(2 * j, 0).setIdentity();
    H.block<2, 2>(2 * j, 2) = Eigen::Matrix2d::Identity() * (ks[j] / 30.0);
    R.block<2, 2>(2 * j, 2 * j) = L.R;
    e.segment<2>(2 * j) = Eigen::Vector2d(L.z_cm.x, L.z_cm.y) - mu.head<2>();
  }
  const auto log_evidence = [&](double velocity_var, Eigen::Vector2d* v) {
    Eigen::Matrix4d S0 = Eigen::Matrix4d::Zero();
    S0.topLeftCorner<2, 2>() = P0;
    S0(2, 2) = S0(3, 3) = velocity_var;
    const Eigen::LDLT<Eigen::MatrixXd> ldlt(H * S0 * H.transpose() + R);
    const Eigen::VectorXd solved = ldlt.solve(e);
    if (v) *v = (S0 * H.transpose() * solved).tail<2>();
    return -0.5 * e.dot(solved) - 0.5 * ldlt.vectorD().array().log().sum();
  };
  const double rest = log_evidence(0.0, nullptr);
  const double kicked = log_evidence(150.0 * 150.0, &velocity);
  const double odds = (1.0 - std::exp(-1.0 / 30.0)) * std::exp(kicked - rest);
  share = odds / (1.0 + odds);
}

}  // namespace
}  // namespace activesense

int main(int argc, char** argv) {
  using namespace activesense;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--help") == 0) {
      std::printf(
          "usage: kick_trace\n\nFrame by frame around a watched opponent kick from 95-150 cm "
          "(the premise test's trials): the ball filter's kicked share, v_b and kick bound next "
          "to an ideal observer of the same detections; then totals over the far trials of the "
          "first 400. No flags besides --help.\n");
      return 0;
    }
    std::fprintf(stderr, "kick_trace: unknown argument '%s' (see --help)\n", argv[i]);
    return 2;
  }
  int far = 0, filter_seen = 0, ideal_seen = 0, bound_shut_at_kick = 0, shut_frames = 0;
  std::vector<double> filter_share5, ideal_share5;
  for (int i = 0; i < 400; ++i) {
    const std::uint64_t seed = 77000 + 10 * static_cast<std::uint64_t>(i);
    const KickRun r = run(seed);
    if (r.range_at_kick_cm < 95.0 || r.range_at_kick_cm > 150.0) continue;
    ++far;
    bool f_seen = false, i_seen = false;
    for (int k = 1; k <= 5; ++k) {
      double share;
      Eigen::Vector2d v;
      ideal(r, k, share, v);
      f_seen |= r.frames[k].v_b > 100.0;
      i_seen |= share > 0.5 && v.norm() > 100.0;
      shut_frames += !r.frames[k].kick_possible;
    }
    filter_seen += f_seen;
    ideal_seen += i_seen;
    bound_shut_at_kick += !r.frames[1].kick_possible;
    double share5;
    Eigen::Vector2d v5;
    ideal(r, 5, share5, v5);
    filter_share5.push_back(r.frames[5].kicked_share);
    ideal_share5.push_back(share5);
    if (far > 3) continue;
    std::printf("seed %llu, %.0f cm at the kick; frame 0 is the one before the kick\n",
                static_cast<unsigned long long>(seed), r.range_at_kick_cm);
    std::printf(
        "frame  detection (along, across the kick from the rest estimate, cm)  kick bound cm  "
        "kicks expected  kicked share  particles > 0.5  kicked |v|  v_b  | ideal share  |v|\n");
    const Eigen::Vector2d rest = r.rest_info.inverse() * r.rest_info_z;
    for (int k = 0; k <= 5; ++k) {
      const FrameLog& L = r.frames[k];
      double share = 0.0;
      Eigen::Vector2d v = Eigen::Vector2d::Zero();
      if (k > 0) ideal(r, k, share, v);
      char det[64] = "none";
      if (L.detected) {
        const double dx = L.z_cm.x - rest(0), dy = L.z_cm.y - rest(1);
        const double c = std::cos(r.kick_direction_rad), s = std::sin(r.kick_direction_rad);
        std::snprintf(det, sizeof det, "%6.1f %6.1f", c * dx + s * dy, c * dy - s * dx);
      }
      std::printf("%5d  %-13s  %6.0f  %3s  %6.3f  %6.3f  %5.0f  %5.0f  | %6.3f  %5.0f\n", k, det,
                  L.at_least_cm, L.kick_possible ? "yes" : "no", L.kicked_share, L.kicked_majority,
                  L.kicked_speed_cm_s, L.v_b, k > 0 ? share : 0.0, v.norm());
    }
  }
  const auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.empty() ? 0.0 : v[v.size() / 2];
  };
  std::printf(
      "far trials (95-150 cm at the kick) of the first 400: %d; v_b > 100 cm/s within 5 frames: "
      "filter %d, ideal %d; kicks shut off by the bound at the kick frame in %d, in %d of the %d "
      "frames 1-5; median kicked share at frame 5: filter %.3f, ideal %.3f\n",
      far, filter_seen, ideal_seen, bound_shut_at_kick, shut_frames, 5 * far, median(filter_share5),
      median(ideal_share5));
  return 0;
}
