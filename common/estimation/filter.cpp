// The Rao-Blackwellised particle filter; see filter.hpp for the contract.
#include "estimation/filter.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numeric>

namespace activesense {
namespace {

constexpr double kTwoPi = 2.0 * kPi;
// The at-rest mode's share of a ball the filter starts from one detection, or from none, or a
// held one: the world's ball starts at rest, but a ball first seen may be rolling; even odds, and
// the detections decide within a few frames. A ball re-acquired after repeated rejections is not
// where it was: likely kicked, else as likely still rolling as at rest.
constexpr double kUnseenRestShare = 0.5;
constexpr double kReacquiredKickedShare = 0.5;
constexpr double kReacquiredRestShare = 0.25;

// cos and sin of a small angle by their Taylor series (exact to 1e-12 below 0.05 rad).
void small_sincos(double a, double& c, double& s) {
  const double a2 = a * a;
  c = 1.0 - a2 * (0.5 - a2 * (1.0 / 24.0 - a2 / 720.0));
  s = a * (1.0 - a2 * (1.0 / 6.0 - a2 * (1.0 / 120.0 - a2 / 5040.0)));
}

// The Gaussian density of each innovation up to the 2π shared by all modes and particles (exp
// stays the scalar libm call: a vector exp would round differently).
void likelihoods(BallInnovations& in, int n) {
  const double* const d2 = in.d2();
  const double* const det = in.det();
  double* const lik = in.lik();
  for (int i = 0; i < n; ++i) lik[i] = std::exp(-0.5 * d2[i]) / std::sqrt(det[i]);
}

// The ball's kernels at the width the filter runs them (ball_lanes.hpp).
void predict_mode(bool avx, BallModeArrays& mode, const lanes::RollingPrediction& k) {
  lanes::predict_mode(avx, mode.lanes(), k);
}
void innovate_mode(bool avx, BallModeArrays& mode, lanes::PoseLanes pose, const lanes::Detected& z,
                   BallInnovations& out) {
  lanes::innovate_mode(avx, mode.lanes(), pose, z, out.lanes());
}
void correct_mode(bool avx, BallModeArrays& mode, BallInnovations& in) {
  lanes::correct_mode(avx, mode.lanes(), in.lanes());
}
void mix_modes(bool avx, BallModeArrays& rest, BallModeArrays& rolling, BallModeArrays& kicked,
               double* rest_prob, double* kick_prob, const lanes::ModeTransitions& t) {
  lanes::mix_modes(avx, rest.lanes(), rolling.lanes(), kicked.lanes(), rest_prob, kick_prob, t);
}

// A copy of `mode` as the at-rest mode holds it: the same positions, velocity exactly 0 and no
// velocity covariance.
void at_rest_from(const BallModeArrays& mode, BallModeArrays& rest) {
  rest = mode;
  for (int k : {2, 3}) std::fill(rest.mean(k), rest.mean(k) + rest.size(), 0.0);
  for (int e = 0; e < 16; ++e) {
    if (e % 4 < 2 && e / 4 < 2) continue;
    std::fill(rest.cov(e), rest.cov(e) + rest.size(), 0.0);
  }
}

// Adds w (P + (m - mu)(m - mu)ᵀ) to `acc`: one component of a moment match. Left to Eigen, whose
// packet code beat the element-by-element loop here.
void add_moment(Eigen::Matrix4d& acc, double w, const Eigen::Vector4d& m, const Eigen::Matrix4d& P,
                const Eigen::Vector4d& mu) {
  const Eigen::Vector4d d = m - mu;
  acc += w * (P + d * d.transpose());
}

}  // namespace

BallPoseFilter::BallPoseFilter(const WorldParams& world, const FilterParams& params,
                               const FieldGeometry& field, bool opponent_plays)
    : world_(world),
      params_(params),
      field_(field),
      kicking_(opponent_plays && params.ball_kick_rate_per_s > 0.0),
      our_fastest_push_cm_s_(std::hypot(world.max_forward_cm_s, world.max_sideways_cm_s) *
                             world.body_push_speed_ratio) {
  set_avx_lanes(true);
}

void BallPoseFilter::set_avx_lanes(bool wanted) { avx_lanes_ = wanted && lanes::avx_available(); }

void BallPoseFilter::reset(const Pose& c, const Detection* first_ball, Rng& rng) {
  const int n = params_.particle_count;
  x_.assign(n, 0.0);
  y_.assign(n, 0.0);
  th_.assign(n, 0.0);
  cos_th_.assign(n, 1.0);
  sin_th_.assign(n, 0.0);
  w_.assign(n, 1.0 / n);
  ball_.assign(n, Eigen::Vector4d::Zero(), Eigen::Matrix4d::Identity() * 1e4);
  for (int i = 0; i < n; ++i) {
    x_[i] = c.x_cm + params_.initial_belief_sd_cm * rng.normal();
    y_[i] = c.y_cm + params_.initial_belief_sd_cm * rng.normal();
    set_heading(i, wrap_angle(c.theta_rad + params_.initial_belief_sd_rad * rng.normal()));
  }
  pending_ = {};
  pending_dist_cm_ = pending_turn_rad_ = pending_dt_s_ = 0.0;
  ball_held_ = false;
  ball_rejections_ = 0;
  if (first_ball != nullptr) {
    reset_ball_from(*first_ball, 0.0, kUnseenRestShare);
  } else {
    // No detection: the ball is somewhere on the field.
    const double pos_var =
        params_.ball_unknown_position_sd_cm * params_.ball_unknown_position_sd_cm;
    const double vel_var =
        params_.ball_unknown_velocity_sd_cm_s * params_.ball_unknown_velocity_sd_cm_s;
    for (int i = 0; i < n; ++i) {
      ball_.cov(0)[i] = ball_.cov(5)[i] = pos_var;
      ball_.cov(10)[i] = ball_.cov(15)[i] = vel_var;
    }
    if (kicking()) {
      kick_ = ball_;
      kick_prob_.assign(n, 0.0);
      at_rest_from(ball_, rest_);
      rest_prob_.assign(n, kUnseenRestShare);
    }
  }
  refresh_mean();
}

void BallPoseFilter::reset_ball_from(const Detection& d, double kicked_share, double rest_share) {
  const double vel_var =
      params_.ball_initial_velocity_sd_cm_s * params_.ball_initial_velocity_sd_cm_s;
  const double range_var =
      world_.ball_range_variance_cm2 + world_.ball_range_variance_per_cm * d.range_cm;
  const double across_sd = d.range_cm * world_.ball_bearing_sd_rad;
  for (int i = 0; i < particle_count(); ++i) {
    const double c = std::cos(th_[i] + d.bearing_rad), s = std::sin(th_[i] + d.bearing_rad);
    Eigen::Matrix2d rot;
    rot << c, -s, s, c;
    const Eigen::Matrix2d local = Eigen::Vector2d(range_var, across_sd * across_sd).asDiagonal();
    Eigen::Matrix4d P = Eigen::Matrix4d::Zero();
    P.topLeftCorner<2, 2>() = rot * local * rot.transpose();
    P(2, 2) = P(3, 3) = vel_var;
    ball_.set(i, {x_[i] + d.range_cm * c, y_[i] + d.range_cm * s, 0.0, 0.0}, P);
  }
  if (kicking()) {
    // The kicked mode starts at the detection with the kick's velocity prior.
    const double kick_var = params_.ball_kick_velocity_sd_cm_s * params_.ball_kick_velocity_sd_cm_s;
    kick_ = ball_;
    for (int i = 0; i < particle_count(); ++i) kick_.cov(10)[i] = kick_.cov(15)[i] = kick_var;
    kick_prob_.assign(particle_count(), kicked_share);
    at_rest_from(ball_, rest_);
    rest_prob_.assign(particle_count(), rest_share);
  }
  ball_rejections_ = 0;
}

void BallPoseFilter::apply_motion(Rng& rng) {
  if (pending_dt_s_ <= 0.0) return;
  const double scale = params_.motion_noise_scale;
  const double dist_m = pending_dist_cm_ / 100.0;
  const double sd_along = scale * world_.odometry_along_sd_cm_per_m * std::sqrt(dist_m);
  const double sd_across = scale * world_.odometry_across_sd_cm_per_m * std::sqrt(dist_m);
  const double sd_head =
      scale * std::hypot(world_.odometry_heading_sd_rad_per_m * std::sqrt(dist_m),
                         world_.odometry_turn_sd_per_rad * std::sqrt(pending_turn_rad_));
  const double len = std::hypot(pending_.x_cm, pending_.y_cm);
  const double dx = len > 1e-12 ? pending_.x_cm / len : 1.0;
  const double dy = len > 1e-12 ? pending_.y_cm / len : 0.0;
  const bool moved = pending_dist_cm_ > 0.0 || pending_turn_rad_ > 0.0;
  // The same draws from a local copy of the stream, handed back after the loop: through the
  // reference every draw loaded and stored the generator's state (the compiler cannot tell it
  // apart from the particles' arrays); the copy's state stays in registers.
  Rng draws = rng;
  for (int i = 0; i < particle_count(); ++i) {
    double mx = pending_.x_cm, my = pending_.y_cm, mth = pending_.theta_rad;
    if (moved) {
      const double a = sd_along * draws.normal(), b = sd_across * draws.normal();
      mx += a * dx - b * dy;
      my += a * dy + b * dx;
      mth += sd_head * draws.normal();
    }
    const double c = cos_th_[i], s = sin_th_[i];
    x_[i] += c * mx - s * my;
    y_[i] += s * mx + c * my;
    if (std::abs(mth) < 0.05) {
      // Rotate the cached cos/sin instead of recomputing them, with one Newton step back onto the
      // unit circle so rounding cannot accumulate.
      double dc, ds;
      small_sincos(mth, dc, ds);
      double nc = c * dc - s * ds, ns = s * dc + c * ds;
      const double k = 0.5 * (3.0 - (nc * nc + ns * ns));
      th_[i] = wrap_angle(th_[i] + mth);
      cos_th_[i] = nc * k;
      sin_th_[i] = ns * k;
    } else {
      set_heading(i, wrap_angle(th_[i] + mth));
    }
  }
  rng = draws;
  // Ball: constant-velocity prediction with rolling friction on the mean and white-acceleration
  // process noise on the covariance; a held ball follows each particle's grab point.
  const double dt = pending_dt_s_;
  if (ball_held_) {
    for (int i = 0; i < particle_count(); ++i) {
      ball_.set_mean(i, {x_[i] + world_.grab_window_ahead_cm * cos_th_[i],
                         y_[i] + world_.grab_window_ahead_cm * sin_th_[i], 0.0, 0.0});
    }
    if (kicking()) {
      kick_.copy_means_from(ball_);
      rest_.copy_means_from(ball_);
    }
  } else {
    const double q = params_.ball_accel_sd_cm_s2 * params_.ball_accel_sd_cm_s2;
    const double q4 = q * dt * dt * dt * dt / 4.0;
    const double q3 = q * dt * dt * dt / 2.0;
    const double q2 = q * dt * dt;
    const double hx = world_.half_length_cm(), hy = world_.half_width_cm();
    // With an opponent its kicked ball meets our robot's body as a wall (the world's rule, in
    // sim/world.cpp bounce_off_our_body): each particle knows where its body is. Its own pushes
    // are slower than our_fastest_push and follow the usual contact rules, which the filter leaves
    // to the detections, as without an opponent.
    const double back = -(world_.body_length_cm / 2.0 + world_.ball_radius_cm);
    const double front = world_.grab_window_ahead_cm;
    const double side = world_.body_width_cm / 2.0 + world_.ball_radius_cm;
    const double fastest_push2 = our_fastest_push_cm_s_ * our_fastest_push_cm_s_;
    // The body's walking velocity in its own frame, from the odometry over the prediction (one
    // frame while a ball may be fast, see update): the legs report the commanded motion, which is
    // the velocity the world's body has.
    const double body_vx = pending_.x_cm / dt, body_vy = pending_.y_cm / dt;
    // Called for a ball faster than our fastest push only (a NaN speed included, as before).
    const auto bounce_off_body = [&](int i, Eigen::Vector4d& m, Eigen::Matrix4d& P) {
      const double c = cos_th_[i], s = sin_th_[i];
      const double dx = m(0) - x_[i], dy = m(1) - y_[i];
      double rx = c * dx + s * dy, ry = -s * dx + c * dy;  // the ball in the particle's body frame
      if (rx <= back || rx >= front || std::abs(ry) >= side) return;
      double nx = 1.0, ny = 0.0;
      const double to_front = front - rx, to_back = rx - back, to_side = side - std::abs(ry);
      if (to_front <= to_back && to_front <= to_side) {
        rx = front;
      } else if (to_back <= to_side) {
        rx = back;
        nx = -1.0;
      } else {
        ry = std::copysign(side, ry);
        nx = 0.0;
        ny = std::copysign(1.0, ry);
      }
      m(0) = x_[i] + c * rx - s * ry;
      m(1) = y_[i] + s * rx + c * ry;
      const double fx = c * nx - s * ny, fy = s * nx + c * ny;  // the face's normal, field frame
      // The bounce is relative to the walking body, as in the world: a body walking into the ball
      // sends it off faster than a wall would, one walking away slower.
      const double ux = c * body_vx - s * body_vy, uy = s * body_vx + c * body_vy;
      const double rvx = m(2) - ux, rvy = m(3) - uy;
      const double vn = rvx * fx + rvy * fy;
      if (vn >= 0.0) return;  // already leaving the body
      // v' = u + e (I − 2 n nᵀ)(v − u), u the body's velocity (known from the odometry): the same
      // linear map e (I − 2 n nᵀ) carries the velocity's covariance.
      const double e = world_.wall_restitution;
      Eigen::Matrix4d J = Eigen::Matrix4d::Identity();
      J(2, 2) = e * (1.0 - 2.0 * fx * fx);
      J(2, 3) = J(3, 2) = -2.0 * e * fx * fy;
      J(3, 3) = e * (1.0 - 2.0 * fy * fy);
      m(2) = ux + (J(2, 2) * rvx + J(2, 3) * rvy);
      m(3) = uy + (J(3, 2) * rvx + J(3, 3) * rvy);
      P = J * P * J.transpose();
    };
    // The rolling and kicked modes roll alike; they differ in how they were entered (mix_modes).
    // The at-rest mode is not predicted.
    lanes::RollingPrediction rolling;
    rolling.dt = dt;
    rolling.slow_down_cm_s = world_.ball_deceleration_cm_s2 * dt;
    rolling.q4 = q4;
    rolling.q3 = q3;
    rolling.q2 = q2;
    rolling.hx = hx;
    rolling.hy = hy;
    rolling.restitution = world_.wall_restitution;
    predict_mode(avx_lanes_, ball_, rolling);
    if (kicking()) {
      // Each particle's modes: prediction, the bounce off its body, then their restart; passes
      // over all particles in turn do the same operations per particle as one pass of all.
      predict_mode(avx_lanes_, kick_, rolling);
      for (BallModeArrays* mode : {&ball_, &kick_}) {
        const double* vx = mode->mean(2);
        const double* vy = mode->mean(3);
        for (int i = 0; i < particle_count(); ++i) {
          if (vx[i] * vx[i] + vy[i] * vy[i] <= fastest_push2) continue;
          Eigen::Vector4d m = mode->mean_of(i);
          Eigen::Matrix4d P = mode->cov_of(i);
          bounce_off_body(i, m, P);
          mode->set(i, m, P);
        }
      }
      // The at-rest mode is not predicted: it stays where it is, exactly.
      mix_modes(avx_lanes_, rest_, ball_, kick_, rest_prob_.data(), kick_prob_.data(),
                mode_transitions(dt));
    }
  }
  pending_ = {};
  pending_dist_cm_ = pending_turn_rad_ = pending_dt_s_ = 0.0;
}

lanes::ModeTransitions BallPoseFilter::mode_transitions(double dt_s) const {
  // The interacting-multiple-model step over dt_s: a ball at rest or rolling is kicked at the kick
  // rate (its velocity gets the kick's prior, the position the displacement of a kick at a uniform
  // moment within dt_s); a ball at rest is set rolling at the push rate (with the push's velocity
  // prior), a rolling one comes to rest at the stop rate, a kicked one is taken for a rolling one
  // again at the exit rate (never straight for one at rest: it has to slow down first); each mode
  // then restarts from the mixture of what flows into it, moment-matched (mix_modes).
  const auto within = [dt_s](double rate_per_s) { return 1.0 - std::exp(-rate_per_s * dt_s); };
  lanes::ModeTransitions t{};
  t.p_kick = kick_possible_ ? within(params_.ball_kick_rate_per_s) : 0.0;
  t.p_push = within(params_.ball_rest_push_rate_per_s);
  t.p_stop = within(params_.ball_rolling_stop_rate_per_s);
  t.p_exit = within(params_.ball_kicked_mode_exit_rate_per_s);
  // A velocity change of variance v at a uniform moment within dt_s, column-major: the velocity
  // gets v, the position v dt²/3 (the mean square of the time left), v dt/2 across.
  const auto impulse = [dt_s](double v, double* out) {
    out[0] = out[5] = v * dt_s * dt_s / 3.0;
    out[8] = out[2] = out[13] = out[7] = v * dt_s / 2.0;
    out[10] = out[15] = v;
  };
  impulse(params_.ball_kick_velocity_sd_cm_s * params_.ball_kick_velocity_sd_cm_s, t.kick_impulse);
  impulse(params_.ball_initial_velocity_sd_cm_s * params_.ball_initial_velocity_sd_cm_s,
          t.push_impulse);
  return t;
}

void BallPoseFilter::flush(Rng& rng) {
  apply_motion(rng);
  refresh_mean();
}

void BallPoseFilter::update(const FrameObservation& obs, Rng& rng) {
  pending_ = compose(pending_, obs.odometry);
  pending_dist_cm_ += std::hypot(obs.odometry.x_cm, obs.odometry.y_cm);
  pending_turn_rad_ += std::abs(obs.odometry.theta_rad);
  pending_dt_s_ += world_.frame_dt_s();
  bool useful = false;
  for (int k = 0; k < obs.detection_count; ++k)
    useful |= obs.detections[k].object != ObjectId::kOpponent;
  // A kicked ball rolling fast is predicted frame by frame, so that it meets our body (where each
  // particle's pose puts it) in the frame it does: a deferred prediction would carry the ball
  // through the robot while it, close in front, goes unseen. Any mode the filter believes in
  // counts, not only the one the estimate follows: a kick just seen is still the less probable
  // mode for a few frames, and its ball would otherwise pass through the body meanwhile.
  if (kicking() && !ball_held_ && fast_ball_share_ >= kGateMinModeShare) useful = true;
  if (!useful) return;
  apply_motion(rng);
  for (int k = 0; k < obs.detection_count; ++k) {
    const Detection& d = obs.detections[k];
    if (d.object == ObjectId::kBall) {
      if (!ball_held_) ball_update(d);
    } else if (is_landmark(d.object)) {
      landmark_update(d);
    }
  }
  normalise_and_maybe_resample(rng);
  refresh_mean();
}

void BallPoseFilter::ball_update(const Detection& d) {
  const int n = particle_count();
  const bool with_kicked_mode = kicking();
  lanes::Detected z;
  z.range_cm = d.range_cm;
  z.range_var = world_.ball_range_variance_cm2 + world_.ball_range_variance_per_cm * d.range_cm;
  const double across_sd = d.range_cm * world_.ball_bearing_sd_rad;
  z.across_var = across_sd * across_sd;
  z.cb = std::cos(d.bearing_rad);
  z.sb = std::sin(d.bearing_rad);
  innov_.resize(n);
  const lanes::PoseLanes pose{x_.data(), y_.data(), cos_th_.data(), sin_th_.data()};
  innovate_mode(avx_lanes_, ball_, pose, z, innov_);
  if (with_kicked_mode) {
    kick_innov_.resize(n);
    innovate_mode(avx_lanes_, kick_, pose, z, kick_innov_);
    rest_innov_.resize(n);
    innovate_mode(avx_lanes_, rest_, pose, z, rest_innov_);
  }
  // The gate reads normalised weights: a landmark update earlier in this frame leaves them
  // unnormalised, and the raw sum Σ wᵢ d²ᵢ then gated on their scale, not on the ball.
  double weighted_d2 = 0.0, weight_sum = 0.0;
  for (int i = 0; i < n; ++i) {
    double d2 = innov_.d2()[i];
    if (with_kicked_mode) {
      d2 = gated_d2(
          {.rolling = rolling_share(i), .kicked = kick_prob_[i], .at_rest = rest_prob_[i]},
          {.rolling = d2, .kicked = kick_innov_.d2()[i], .at_rest = rest_innov_.d2()[i]});
    }
    weighted_d2 += w_[i] * d2;
    weight_sum += w_[i];
  }
  if (!(weight_sum > 0.0) || weighted_d2 > params_.ball_gate_chi2 * weight_sum) {
    // An outlier, or a ball no mode expected there: after repeated rejections re-acquire it,
    // likely kicked (with the kicked mode) since it is not where it was.
    if (++ball_rejections_ >= params_.ball_reacquire_after_rejections)
      reset_ball_from(d, with_kicked_mode ? kReacquiredKickedShare : 0.0, kReacquiredRestShare);
    return;
  }
  ball_rejections_ = 0;
  likelihoods(innov_, n);
  correct_mode(avx_lanes_, ball_, innov_);
  if (!with_kicked_mode) {
    for (int i = 0; i < n; ++i) w_[i] *= innov_.lik()[i] + 1e-300;
    return;
  }
  likelihoods(kick_innov_, n);
  correct_mode(avx_lanes_, kick_, kick_innov_);
  likelihoods(rest_innov_, n);
  // The at-rest mode's velocity has no covariance, so its gain leaves the velocity at exactly 0.
  correct_mode(avx_lanes_, rest_, rest_innov_);
  for (int i = 0; i < n; ++i) {
    const double ps = rest_prob_[i] * rest_innov_.lik()[i];
    const double pr = rolling_share(i) * innov_.lik()[i];
    const double pk = kick_prob_[i] * kick_innov_.lik()[i];
    const double total = (ps + pr) + pk;
    if (total > 0.0) {
      kick_prob_[i] = pk / total;
      rest_prob_[i] = ps / total;
    }
    w_[i] *= total + 1e-300;
  }
}

void BallPoseFilter::landmark_update(const Detection& d) {
  const int idx = landmark_index(d.object);
  const bool goal = idx >= 6;
  const double range_sd = goal ? world_.goal_range_sd_cm : world_.marker_range_sd_cm;
  const double bearing_sd = goal ? world_.goal_bearing_sd_rad : world_.marker_bearing_sd_rad;
  const Vec2 at = field_.landmark_cm[idx];
  const double eps = params_.landmark_outlier_probability;
  // The outlier density is uniform over the range span and the camera's bearing span.
  const double outlier = eps / (world_.max_range_cm * world_.camera_hfov_rad);
  const double cb = std::cos(d.bearing_rad), sb = std::sin(d.bearing_rad);
  const double norm = 1.0 / (kTwoPi * range_sd * bearing_sd);
  for (int i = 0; i < particle_count(); ++i) {
    const double ex = at.x - x_[i], ey = at.y - y_[i];
    const double range = std::sqrt(ex * ex + ey * ey);
    // Bearing error: the angle between the expected direction and the measured one in the field.
    const double mx = cos_th_[i] * cb - sin_th_[i] * sb, my = sin_th_[i] * cb + cos_th_[i] * sb;
    const double bearing_err = atan2_near_axis(mx * ey - my * ex, mx * ex + my * ey);
    const double zr = (d.range_cm - range) / range_sd, zb = bearing_err / bearing_sd;
    const double g = norm * std::exp(-0.5 * (zr * zr + zb * zb));
    w_[i] *= (1.0 - eps) * g + outlier;
  }
}

void BallPoseFilter::normalise_and_maybe_resample(Rng& rng) {
  const int n = particle_count();
  double sum = 0.0;
  for (double w : w_) sum += w;
  if (!(sum > 0.0) || !std::isfinite(sum)) {
    std::fill(w_.begin(), w_.end(), 1.0 / n);
    return;
  }
  double sum2 = 0.0;
  for (double& w : w_) {
    w /= sum;
    sum2 += w * w;
  }
  if (1.0 / sum2 >= params_.resample_ess_fraction * n) return;
  // Low-variance resampling.
  scratch_idx_.resize(n);
  const double step = 1.0 / n;
  double u = rng.uniform() * step, c = w_[0];
  for (int i = 0, j = 0; i < n; ++i) {
    while (u > c && j < n - 1) c += w_[++j];
    scratch_idx_[i] = j;
    u += step;
  }
  // Gathered into a scratch array that then trades places with the particles' one: no heap
  // allocation once the scratch arrays have their size.
  const auto gather = [&](auto& v, auto& scratch) {
    scratch.resize(n);
    for (int i = 0; i < n; ++i) scratch[i] = v[scratch_idx_[i]];
    v.swap(scratch);
  };
  gather(x_, scratch_w_);
  gather(y_, scratch_w_);
  gather(th_, scratch_w_);
  gather(cos_th_, scratch_w_);
  gather(sin_th_, scratch_w_);
  ball_.gather(scratch_idx_, scratch_modes_);
  if (kicking()) {
    kick_.gather(scratch_idx_, scratch_modes_);
    gather(kick_prob_, scratch_w_);
    rest_.gather(scratch_idx_, scratch_modes_);
    gather(rest_prob_, scratch_w_);
  }
  std::fill(w_.begin(), w_.end(), step);
  refresh_mean();
  // A few particles scattered around the mean for recovery from a wrong belief.
  const int randoms = static_cast<int>(std::lround(params_.random_particle_fraction * n));
  for (int k = 0; k < randoms; ++k) {
    const int i = static_cast<int>(rng.below(n));
    x_[i] = mean_pose_.x_cm + params_.random_particle_sd_cm * rng.normal();
    y_[i] = mean_pose_.y_cm + params_.random_particle_sd_cm * rng.normal();
    set_heading(i,
                wrap_angle(mean_pose_.theta_rad + params_.random_particle_sd_rad * rng.normal()));
  }
}

void BallPoseFilter::refresh_mean() {
  double mx = 0, my = 0, mc = 0, ms = 0;
  double bx = 0, by = 0, bvx = 0, bvy = 0, fast = 0;
  const std::size_t n = particle_count();
  const double* const rolling = ball_.mean(0);
  const double* const kicked = kicking() ? kick_.mean(0) : rolling;
  const double* const at_rest = kicking() ? rest_.mean(0) : rolling;
  const double fastest_push2 = our_fastest_push_cm_s_ * our_fastest_push_cm_s_;
  const auto is_fast = [&](const double* mode, int i) {
    const double vx = mode[2 * n + i], vy = mode[3 * n + i];
    return vx * vx + vy * vy > fastest_push2 ? 1.0 : 0.0;
  };
  for (int i = 0; i < particle_count(); ++i) {
    const double w = w_[i];
    mx += w * x_[i];
    my += w * y_[i];
    mc += w * cos_th_[i];
    ms += w * sin_th_[i];
    // The estimate follows each particle's more probable mode, kicked against not kicked and then
    // at rest against rolling: a resting ball's estimate is not stirred by the small kicked share
    // every detection keeps (it did stir the approach: legs touched the ball twice as often), and
    // a believed kick shows its full speed at once.
    const double* b = rolling + i;
    if (kicking()) {
      if (kick_prob_[i] > 0.5)
        b = kicked + i;
      else if (rest_prob_[i] >= rolling_share(i))
        b = at_rest + i;
    }
    // Averaged in each particle's own frame: the controllers, the head and the features read the
    // ball relative to the robot, and field-frame means over particles whose headings spread by σ
    // shorten it by about exp(−σ²/2) (6 % at the initial 20°: 9 cm at 1.5 m, and as much of a
    // kicked ball's speed).
    const double c = cos_th_[i], s = sin_th_[i];
    const double dx = b[0] - x_[i], dy = b[n] - y_[i];
    bx += w * (c * dx + s * dy);
    by += w * (c * dy - s * dx);
    bvx += w * (c * b[2 * n] + s * b[3 * n]);
    bvy += w * (c * b[3 * n] - s * b[2 * n]);
    if (kicking())
      fast += w * (rolling_share(i) * is_fast(rolling, i) + kick_prob_[i] * is_fast(kicked, i));
  }
  fast_ball_share_ = fast;
  mean_pose_ = {mx, my, std::atan2(ms, mc)};
  mean_ball_ = to_field_frame(mean_pose_, {bx, by});
  mean_ball_velocity_ = rotate({bvx, bvy}, mean_pose_.theta_rad);
}

void BallPoseFilter::on_grabbed(Rng& rng) {
  apply_motion(rng);
  ball_held_ = true;
  const double held_var = params_.ball_held_sd_cm * params_.ball_held_sd_cm;
  for (int i = 0; i < particle_count(); ++i) {
    ball_.set(i,
              {x_[i] + world_.grab_window_ahead_cm * cos_th_[i],
               y_[i] + world_.grab_window_ahead_cm * sin_th_[i], 0.0, 0.0},
              Eigen::Vector4d::Constant(held_var).asDiagonal());
  }
  if (kicking()) {
    kick_ = ball_;
    kick_prob_.assign(particle_count(), 0.0);
    at_rest_from(ball_, rest_);
    rest_prob_.assign(particle_count(), kUnseenRestShare);
  }
  refresh_mean();
}

void BallPoseFilter::set_heading(int i, double theta_rad) {
  th_[i] = theta_rad;
  cos_th_[i] = std::cos(theta_rad);
  sin_th_[i] = std::sin(theta_rad);
}

void BallPoseFilter::on_released() { ball_held_ = false; }

void BallPoseFilter::on_grab_missed() {
  const double v = params_.ball_grab_missed_sd_cm * params_.ball_grab_missed_sd_cm;
  for (BallModeArrays* mode : {&ball_, &kick_, &rest_}) {
    for (int i = 0; i < mode->size(); ++i) {
      mode->cov(0)[i] += v;
      mode->cov(5)[i] += v;
    }
  }
}

Eigen::Vector4d BallPoseFilter::ball_mean(int i) const {
  if (!kicking()) return ball_.mean_of(i);
  return (rest_prob_[i] * rest_.mean_of(i) + rolling_share(i) * ball_.mean_of(i)) +
         kick_prob_[i] * kick_.mean_of(i);
}

Eigen::Matrix4d BallPoseFilter::ball_cov(int i) const {
  if (!kicking()) return ball_.cov_of(i);
  const Eigen::Vector4d mu = ball_mean(i);
  Eigen::Matrix4d P = Eigen::Matrix4d::Zero();
  add_moment(P, rest_prob_[i], rest_.mean_of(i), rest_.cov_of(i), mu);
  add_moment(P, rolling_share(i), ball_.mean_of(i), ball_.cov_of(i), mu);
  add_moment(P, kick_prob_[i], kick_.mean_of(i), kick_.cov_of(i), mu);
  return P;
}

Estimate BallPoseFilter::estimate() const {
  Estimate e;
  e.pose = compose(mean_pose_, pending_);
  e.ball_held = ball_held_;
  if (ball_held_) {
    e.ball_cm = to_field_frame(e.pose, {world_.grab_window_ahead_cm, 0.0});
  } else {
    e.ball_cm = mean_ball_ + mean_ball_velocity_ * pending_dt_s_;
    e.ball_velocity_cm_s = mean_ball_velocity_;
  }
  e.ball_relative_cm = to_robot_frame(e.pose, e.ball_cm);
  const Vec2 goal = to_robot_frame(e.pose, field_.target_goal_centre_cm());
  e.goal_bearing_rad = goal.angle();
  return e;
}

Entropies BallPoseFilter::entropies(Rng& rng) {
  flush(rng);
  const int n = particle_count();
  Entropies h;
  const auto entropy_of_bins = [&](auto key_of) {
    scratch_keys_.resize(n);
    scratch_idx_.resize(n);
    for (int i = 0; i < n; ++i) scratch_keys_[i] = key_of(i);
    std::iota(scratch_idx_.begin(), scratch_idx_.end(), 0);
    std::sort(scratch_idx_.begin(), scratch_idx_.end(),
              [&](int a, int b) { return scratch_keys_[a] < scratch_keys_[b]; });
    double total = 0.0, acc = 0.0;
    for (int k = 0; k < n; ++k) {
      acc += w_[scratch_idx_[k]];
      if (k + 1 == n || scratch_keys_[scratch_idx_[k + 1]] != scratch_keys_[scratch_idx_[k]]) {
        if (acc > 0.0) total -= acc * std::log(acc);
        acc = 0.0;
      }
    }
    return total;
  };
  const auto bin = [](double v, double size) {
    return static_cast<std::uint64_t>(static_cast<std::int64_t>(std::floor(v / size)) + (1 << 20));
  };
  h.robot = entropy_of_bins([&](int i) {
    return (bin(x_[i], params_.pose_entropy_cell_cm) << 42) |
           (bin(y_[i], params_.pose_entropy_cell_cm) << 21) |
           bin(th_[i], params_.pose_entropy_cell_rad);
  });
  const Vec2 goal = field_.target_goal_centre_cm();
  const double gbin = params_.goal_bearing_entropy_bin_rad;
  h.goal_bearing = entropy_of_bins([&](int i) {
    const double bearing = wrap_angle(std::atan2(goal.y - y_[i], goal.x - x_[i]) - th_[i]);
    // Bins centred on 0 so that no edge sits at the bearing of a kick.
    return bin(bearing + 0.5 * gbin, gbin);
  });
  // H_b: the moment-matched Gaussian of the ball position over particles.
  Eigen::Vector2d mu = Eigen::Vector2d::Zero();
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  if (kicking()) {
    for (int i = 0; i < n; ++i) mu += w_[i] * ball_mean(i).head<2>();
    const auto add = [&](double w, const BallModeArrays& mode, int i) {
      const Eigen::Vector2d d = Eigen::Vector2d(mode.mean(0)[i], mode.mean(1)[i]) - mu;
      cov += w * (mode.position_cov_of(i) + d * d.transpose());
    };
    for (int i = 0; i < n; ++i) {
      add(w_[i] * rest_prob_[i], rest_, i);
      add(w_[i] * rolling_share(i), ball_, i);
      add(w_[i] * kick_prob_[i], kick_, i);
    }
  } else {
    for (int i = 0; i < n; ++i) mu += w_[i] * Eigen::Vector2d(ball_.mean(0)[i], ball_.mean(1)[i]);
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector2d d = Eigen::Vector2d(ball_.mean(0)[i], ball_.mean(1)[i]) - mu;
      cov += w_[i] * (ball_.position_cov_of(i) + d * d.transpose());
    }
  }
  h.ball = std::log(kTwoPi * std::exp(1.0)) + 0.5 * std::log(std::max(cov.determinant(), 1e-12));
  return h;
}

}  // namespace activesense
