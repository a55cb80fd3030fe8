// The premise test's kick trial and its reference observers (kick_trial.hpp).
#include "support/kick_trial.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "control/controllers.hpp"
#include "episode/episode_params.hpp"

namespace activesense {
namespace {

// The frames from the kick within which v_b and the observers must show it (the test's reading).
constexpr int kFramesRead = 5;

Eigen::Matrix2d information(const Eigen::Matrix2d& covariance) {
  return covariance.ldlt().solve(Eigen::Matrix2d::Identity());
}

}  // namespace

KickObserver::KickObserver(const FilterParams& fp, double frame_dt_s, KickTime kick_time)
    : velocity_var_cm2_s2_(fp.ball_kick_velocity_sd_cm_s * fp.ball_kick_velocity_sd_cm_s),
      frame_dt_s_(frame_dt_s),
      p_kick_per_frame_(1.0 - std::exp(-fp.ball_kick_rate_per_s * frame_dt_s)),
      kick_time_(kick_time) {}

void KickObserver::at_rest(Vec2 z_cm, const Eigen::Matrix2d& R) {
  const Eigen::Matrix2d info = information(R);
  rest_info_ += info;
  rest_info_z_ += info * Eigen::Vector2d(z_cm.x, z_cm.y);
}

void KickObserver::after_kick(int frame, Vec2 z_cm, const Eigen::Matrix2d& R) {
  after_.push_back({frame, Eigen::Vector2d(z_cm.x, z_cm.y), R});
}

// z_q = p0 + v t_q + noise with p0 ~ N(rest mean, rest covariance), v ~ N(0, σ² I), t_q the time
// from the kick (0 before it); marginalised over p0 and v in closed form.
double KickObserver::log_evidence(int kick_frame, Eigen::Vector2d* velocity) const {
  const int m = static_cast<int>(after_.size());
  const Eigen::Matrix2d P0 = information(rest_info_);  // the rest estimate's covariance
  const Eigen::Vector2d rest_cm = P0 * rest_info_z_;
  Eigen::Matrix4d S0 = Eigen::Matrix4d::Zero();
  S0.topLeftCorner<2, 2>() = P0;
  S0(2, 2) = S0(3, 3) = velocity_var_cm2_s2_;
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(2 * m, 4);
  Eigen::MatrixXd S = Eigen::MatrixXd::Zero(2 * m, 2 * m);
  Eigen::VectorXd e(2 * m);
  for (int q = 0; q < m; ++q) {
    const After& a = after_[q];
    const double t_s =
        kick_frame > 0 && a.frame >= kick_frame ? (a.frame - kick_frame + 1) * frame_dt_s_ : 0.0;
    H.block<2, 2>(2 * q, 0).setIdentity();
    H.block<2, 2>(2 * q, 2) = Eigen::Matrix2d::Identity() * t_s;
    S.block<2, 2>(2 * q, 2 * q) = a.R;
    e.segment<2>(2 * q) = a.z - rest_cm;
  }
  S += H * S0 * H.transpose();
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(S);
  const Eigen::VectorXd solved = ldlt.solve(e);
  if (velocity) *velocity = (S0 * H.transpose() * solved).tail<2>();
  return -0.5 * e.dot(solved) - 0.5 * ldlt.vectorD().array().log().sum();
}

KickReading KickObserver::reading(int frame) const {
  KickReading r;
  if (rest_info_.determinant() <= 0.0) return r;  // never seen at rest: nothing to compare with
  const double p = p_kick_per_frame_;
  // Log prior × evidence of each hypothesis: [0] not kicked (by `frame`), [j] kicked at frame j.
  std::vector<double> log_w;
  std::vector<Eigen::Vector2d> v;
  Eigen::Vector2d none;
  log_w.push_back(log_evidence(0, &none) +
                  (kick_time_ == KickTime::kKnown ? std::log1p(-p) : frame * std::log1p(-p)));
  v.push_back(none);
  const int last = kick_time_ == KickTime::kKnown ? 1 : frame;
  for (int j = 1; j <= last; ++j) {
    Eigen::Vector2d vj;
    log_w.push_back(log_evidence(j, &vj) + std::log(p) + (j - 1) * std::log1p(-p));
    v.push_back(vj);
  }
  const double top = *std::max_element(log_w.begin(), log_w.end());
  double total = 0.0, kicked = 0.0;
  Eigen::Vector2d velocity_sum = Eigen::Vector2d::Zero();
  for (std::size_t j = 0; j < log_w.size(); ++j) {
    const double w = std::exp(log_w[j] - top);
    total += w;
    if (j == 0) continue;
    kicked += w;
    velocity_sum += w * v[j];
  }
  r.kicked_probability = kicked / total;
  if (kicked > 0.0) r.velocity_cm_s = velocity_sum / kicked;
  r.seen = r.kicked_probability > 0.5 && r.velocity_cm_s.norm() > 100.0;
  r.seen_by_mean_velocity = r.kicked_probability * r.velocity_cm_s.norm() > 100.0;
  return r;
}

KickModelObserver::KickModelObserver(const FilterParams& fp, const WorldParams& wp,
                                     ModelApproximations a)
    : fp_(fp), wp_(wp), a_(a) {}

void KickModelObserver::restart_at(Vec2 z_cm, const Eigen::Matrix2d& R, double kicked_share) {
  Component rolling{
      false, std::log1p(-kicked_share), {z_cm.x, z_cm.y, 0.0, 0.0}, Eigen::Matrix4d::Zero()};
  rolling.P.topLeftCorner<2, 2>() = R;
  if (a_.process_noise || a_.process_noise_rolling_only || a_.velocity_prior_only) {
    const double v = fp_.ball_initial_velocity_sd_cm_s;
    rolling.P(2, 2) = rolling.P(3, 3) = v * v;
  }
  c_.assign(1, rolling);
  if (kicked_share > 0.0) {
    Component kicked = rolling;
    kicked.kicked = true;
    kicked.log_w = std::log(kicked_share);
    const double kv = fp_.ball_kick_velocity_sd_cm_s * fp_.ball_kick_velocity_sd_cm_s;
    kicked.P(2, 2) = kicked.P(3, 3) = kv;
    c_.push_back(kicked);
  }
}

void KickModelObserver::normalise() {
  double top = -std::numeric_limits<double>::infinity();
  for (const Component& c : c_) top = std::max(top, c.log_w);
  double total = 0.0;
  for (const Component& c : c_) total += std::exp(c.log_w - top);
  const double log_total = top + std::log(total);
  for (Component& c : c_) c.log_w -= log_total;
  log_evidence_ += log_total;
}

// Rolling components are kicked with probability p over dt; with one_kicked_gaussian all kicked
// ones (and with exit_rate all rolling ones) are then merged into one per mode by moments.
void KickModelObserver::kick_entries(double dt_s, bool kicks) {
  const double p = kicks ? 1.0 - std::exp(-fp_.ball_kick_rate_per_s * dt_s) : 0.0;
  // The exit only with the merge: unmerged, every step would double the hypotheses.
  const double p_exit = a_.exit_rate && a_.one_kicked_gaussian
                            ? 1.0 - std::exp(-fp_.ball_kicked_mode_exit_rate_per_s * dt_s)
                            : 0.0;
  const double kv = fp_.ball_kick_velocity_sd_cm_s * fp_.ball_kick_velocity_sd_cm_s;
  Eigen::Matrix4d impulse = Eigen::Matrix4d::Zero();
  impulse(2, 2) = impulse(3, 3) = kv;
  if (a_.filter_order) {  // a kick at a uniform moment within the step just predicted
    impulse(0, 0) = impulse(1, 1) = kv * dt_s * dt_s / 3.0;
    impulse(0, 2) = impulse(2, 0) = impulse(1, 3) = impulse(3, 1) = kv * dt_s / 2.0;
  }
  std::vector<Component> next;
  for (const Component& c : c_) {
    if (!c.kicked) {
      if (p > 0.0) {
        Component k{true, c.log_w + std::log(p), c.m, c.P + impulse};
        if (a_.kick_resets_velocity) {
          k.m.tail<2>().setZero();
          k.P.bottomRows<2>().setZero();
          k.P.rightCols<2>().setZero();
          k.P.bottomRightCorner<2, 2>() = impulse.bottomRightCorner<2, 2>();
          k.P.topRightCorner<2, 2>() = impulse.topRightCorner<2, 2>();
          k.P.bottomLeftCorner<2, 2>() = impulse.bottomLeftCorner<2, 2>();
        }
        next.push_back(k);
      }
      next.push_back({false, c.log_w + std::log1p(-p), c.m, c.P});
    } else {
      if (p_exit > 0.0) next.push_back({false, c.log_w + std::log(p_exit), c.m, c.P});
      next.push_back({true, c.log_w + std::log1p(-p_exit), c.m, c.P});
    }
  }
  c_ = std::move(next);
  if (!a_.one_kicked_gaussian) return;
  std::vector<Component> merged;
  for (const bool kicked : {false, true}) {
    double top = -std::numeric_limits<double>::infinity();
    for (const Component& c : c_)
      if (c.kicked == kicked) top = std::max(top, c.log_w);
    if (!std::isfinite(top)) continue;
    double w = 0.0;
    Eigen::Vector4d m = Eigen::Vector4d::Zero();
    for (const Component& c : c_)
      if (c.kicked == kicked) {
        w += std::exp(c.log_w - top);
        m += std::exp(c.log_w - top) * c.m;
      }
    m /= w;
    Eigen::Matrix4d P = Eigen::Matrix4d::Zero();
    for (const Component& c : c_)
      if (c.kicked == kicked) {
        const Eigen::Vector4d d = c.m - m;
        P += std::exp(c.log_w - top) / w * (c.P + d * d.transpose());
      }
    merged.push_back({kicked, top + std::log(w), m, P});
  }
  c_ = std::move(merged);
}

void KickModelObserver::step(double dt_s, bool kicks) {
  if (!a_.filter_order) kick_entries(dt_s, kicks);
  Eigen::Matrix4d F = Eigen::Matrix4d::Identity();
  F(0, 2) = F(1, 3) = dt_s;
  Eigen::Matrix4d Q = Eigen::Matrix4d::Zero();
  if (a_.process_noise || a_.process_noise_rolling_only || a_.process_noise_kicked_only ||
      a_.acceleration_noise_only) {
    const double q = fp_.ball_accel_sd_cm_s2 * fp_.ball_accel_sd_cm_s2;
    Q(0, 0) = Q(1, 1) = q * std::pow(dt_s, 4) / 4.0;
    Q(0, 2) = Q(2, 0) = Q(1, 3) = Q(3, 1) = q * std::pow(dt_s, 3) / 2.0;
    Q(2, 2) = Q(3, 3) = q * dt_s * dt_s;
  }
  for (Component& c : c_) {
    c.m = F * c.m;
    const bool noisy = a_.process_noise || a_.acceleration_noise_only ||
                       (c.kicked ? a_.process_noise_kicked_only : a_.process_noise_rolling_only);
    c.P = F * c.P * F.transpose();
    if (noisy) c.P += Q;
  }
  if (a_.filter_order) kick_entries(dt_s, kicks);
}

void KickModelObserver::update(Vec2 z_cm, const Eigen::Matrix2d& R) {
  const Eigen::Vector2d z(z_cm.x, z_cm.y);
  if (a_.gate) {
    // The filter's gate: the squared distance to the rolling mode, or to the kicked one where the
    // particle believes in it (kGateMinModeShare 1e-3), each mode moment-matched.
    double kicked_share = 0.0;
    double d2[2] = {std::numeric_limits<double>::infinity(),
                    std::numeric_limits<double>::infinity()};
    for (const bool kicked : {false, true}) {
      double w = 0.0;
      Eigen::Vector2d m = Eigen::Vector2d::Zero();
      for (const Component& c : c_)
        if (c.kicked == kicked) {
          w += std::exp(c.log_w);
          m += std::exp(c.log_w) * c.m.head<2>();
        }
      if (!(w > 0.0)) continue;
      m /= w;
      Eigen::Matrix2d P = Eigen::Matrix2d::Zero();
      for (const Component& c : c_)
        if (c.kicked == kicked) {
          const Eigen::Vector2d d = c.m.head<2>() - m;
          P += std::exp(c.log_w) / w * (c.P.topLeftCorner<2, 2>() + d * d.transpose());
        }
      const Eigen::Vector2d e = z - m;
      d2[kicked] = e.dot((P + R).ldlt().solve(e));
      if (kicked) kicked_share = w;
    }
    double distance2 = d2[0];
    if (kicked_share >= 1e-3) distance2 = std::min(distance2, d2[1]);
    if (1.0 - kicked_share < 1e-3) distance2 = d2[1];
    if (!(distance2 <= fp_.ball_gate_chi2)) {
      if (++rejections_ >= fp_.ball_reacquire_after_rejections) {
        restart_at(z_cm, R, fp_.ball_kick_rate_per_s > 0.0 ? 0.5 : 0.0);
        rejections_ = 0;
      }
      return;
    }
    rejections_ = 0;
  }
  for (Component& c : c_) {
    const Eigen::Matrix2d S = c.P.topLeftCorner<2, 2>() + R;
    const Eigen::LDLT<Eigen::Matrix2d> ldlt(S);
    const Eigen::Vector2d e = z - c.m.head<2>();
    const Eigen::Vector2d solved = ldlt.solve(e);
    c.log_w += -0.5 * e.dot(solved) - 0.5 * ldlt.vectorD().array().log().sum();
    const Eigen::Matrix<double, 4, 2> K =
        c.P.leftCols<2>() * ldlt.solve(Eigen::Matrix2d::Identity());
    c.m += K * e;
    c.P -= K * c.P.topRows<2>();
    c.P = 0.5 * (c.P + c.P.transpose()).eval();
  }
  normalise();
}

void KickModelObserver::frame(int after, bool kick_possible, bool predicted,
                              const std::vector<Vec2>& z_cm,
                              const std::vector<Eigen::Matrix2d>& R) {
  if (c_.empty()) {  // starts at its first detection, as the reference's rest does
    if (!z_cm.empty()) restart_at(z_cm[0], R[0], 0.0);
    return;
  }
  pending_dt_s_ += wp_.frame_dt_s();
  if (a_.deferred_prediction && !predicted) return;
  const bool kicks = (after >= 1 || a_.kicks_during_rest) && (!a_.kick_bound || kick_possible);
  step(pending_dt_s_, kicks);
  pending_dt_s_ = 0.0;
  for (std::size_t k = 0; k < std::min(z_cm.size(), R.size()); ++k) update(z_cm[k], R[k]);
}

Eigen::Vector2d KickModelObserver::more_probable_velocity_cm_s() const {
  const KickReading r = reading();
  return r.kicked_probability > 0.5 ? r.velocity_cm_s : r.rolling_velocity_cm_s;
}

double KickModelObserver::rolling_velocity_sd_cm_s() const {
  double w = 0.0;
  Eigen::Vector2d m = Eigen::Vector2d::Zero();
  for (const Component& c : c_)
    if (!c.kicked) {
      w += std::exp(c.log_w);
      m += std::exp(c.log_w) * c.m.tail<2>();
    }
  if (!(w > 0.0)) return 0.0;
  m /= w;
  Eigen::Matrix2d P = Eigen::Matrix2d::Zero();
  for (const Component& c : c_)
    if (!c.kicked) {
      const Eigen::Vector2d d = c.m.tail<2>() - m;
      P += std::exp(c.log_w) / w * (c.P.bottomRightCorner<2, 2>() + d * d.transpose());
    }
  return std::sqrt(Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(P).eigenvalues().maxCoeff());
}

KickReading KickModelObserver::reading() const {
  KickReading r;
  double kicked = 0.0, rolling = 0.0;
  Eigen::Vector2d v_kicked = Eigen::Vector2d::Zero(), v_rolling = Eigen::Vector2d::Zero();
  for (const Component& c : c_) {
    const double w = std::exp(c.log_w);
    (c.kicked ? kicked : rolling) += w;
    (c.kicked ? v_kicked : v_rolling) += w * c.m.tail<2>();
  }
  const double total = kicked + rolling;
  if (!(total > 0.0)) return r;
  r.kicked_probability = kicked / total;
  if (kicked > 0.0) r.velocity_cm_s = v_kicked / kicked;
  if (rolling > 0.0) v_rolling /= rolling;
  r.rolling_velocity_cm_s = v_rolling;
  // v_b's reading: the more probable mode's velocity.
  r.seen = r.kicked_probability > 0.5 ? r.velocity_cm_s.norm() > 100.0 : v_rolling.norm() > 100.0;
  r.seen_by_mean_velocity =
      (r.kicked_probability * r.velocity_cm_s + (1.0 - r.kicked_probability) * v_rolling).norm() >
      100.0;
  return r;
}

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

KickTrial run_kick_trial(std::uint64_t seed, bool watch,
                         const std::function<void(const KickFrame&)>& on_frame) {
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

  KickTrial t;
  using KT = KickObserver::KickTime;
  KickObserver unknown_time(fp, wp.frame_dt_s(), KT::kUnknown);
  KickObserver unknown_time_estimated_pose(fp, wp.frame_dt_s(), KT::kUnknown);
  KickObserver known_time(fp, wp.frame_dt_s(), KT::kKnown);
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
    const OpponentView view_before = view;
    const bool kick_possible_now = kick_possible(view, fp);
    pf.set_kick_possible(kick_possible_now);
    if (f == kick_frame) t.kick_ruled_out_at_kick = !kick_possible_now;
    pf.update(r.observation, filter_rng);
    const Pose estimated_pose = pf.estimate().pose;  // the filter's robot pose at this frame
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
    const int after = f - kick_frame + 1;  // frames since the kick, this one included
    KickFrame frame{after, w, pf, view_before, kick_possible_now, r.observation, true_ball, {}, {}};
    Eigen::Matrix2d R, R_estimated;
    if (true_ball) {
      const Vec2 z = detection_in_field(w.robot.pose, *true_ball, wp, R);
      const Vec2 z_estimated = detection_in_field(estimated_pose, *true_ball, wp, R_estimated);
      if (after <= 0) {
        unknown_time.at_rest(z, R);
        known_time.at_rest(z, R);
        unknown_time_estimated_pose.at_rest(z_estimated, R_estimated);
      } else if (after <= kFramesRead) {
        unknown_time.after_kick(after, z, R);
        known_time.after_kick(after, z, R);
        unknown_time_estimated_pose.after_kick(after, z_estimated, R_estimated);
      }
    }
    if (after >= 1 && after <= kFramesRead) {
      // Read every frame, as v_b is: a frame without a detection still moves the kick's prior.
      frame.unknown_time = unknown_time.reading(after);
      frame.known_time = known_time.reading(after);
      t.unknown_time_seen |= frame.unknown_time.seen;
      t.known_time_seen |= frame.known_time.seen;
      t.unknown_time_mean_velocity_seen |= frame.unknown_time.seen_by_mean_velocity;
      t.unknown_time_estimated_pose_seen |= unknown_time_estimated_pose.reading(after).seen;
    }
    if (on_frame) on_frame(frame);
    if (after <= 0 && true_ball) {
      for (int k = 0; k < r.observation.detection_count; ++k) {
        const Detection& d = r.observation.detections[k];
        if (d.object != ObjectId::kOpponent) continue;
        ++t.both_seen_before;
        t.read_over_40cm_before +=
            (unit(d.bearing_rad) * d.range_cm - unit(true_ball->bearing_rad) * true_ball->range_cm)
                .norm() > 40.0;
      }
    }
    if (after <= 0) continue;
    // v_b over premise (3)'s 100 cm/s
    const bool fast = pf.estimate().ball_velocity_cm_s.norm() > 100.0;
    if (after <= kFramesRead && fast) t.speed_seen = true;
    if (after <= kFramesRead && true_ball) ++t.detections_in_five_frames;
    seen_in_window |= seen;
    if (after > two_seconds) continue;
    if (t.speed_first_frame == 0 && fast) t.speed_first_frame = after;
    if (after == frames_per_decision) t.speed_over_at_one_decision = fast;
    if (after <= frames_per_decision) t.speed_over_frames_in_decision += fast;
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

}  // namespace activesense
