// The Rao-Blackwellised particle filter; see filter.hpp for the contract.
#include "estimation/filter.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numeric>

namespace activesense {
namespace {

constexpr double kTwoPi = 2.0 * kPi;
// The ball gate counts a mode only above this share of its particle (see ball_update).
constexpr double kGateMinModeShare = 1e-3;

// cos and sin of a small angle by their Taylor series (exact to 1e-12 below 0.05 rad).
void small_sincos(double a, double& c, double& s) {
  const double a2 = a * a;
  c = 1.0 - a2 * (0.5 - a2 * (1.0 / 24.0 - a2 / 720.0));
  s = a * (1.0 - a2 * (1.0 / 6.0 - a2 * (1.0 / 120.0 - a2 / 5040.0)));
}

// The ball's per-particle algebra, written out element by element over the particles' arrays
// (BallModeArrays) and run on two particles at a time: each lane does exactly the operations, in
// exactly the order, of the Eigen expressions they replaced (`F * P * F.transpose() + Q`, the
// Kalman gain `P Hᵀ S⁻¹` with Eigen's 2x2 inverse, `S.determinant()`, `v.dot(Sinv * v)`, the
// moment match), so results stay bit for bit what they were (bench_episode's fingerprint). The
// project builds without -march: no multiply-add is fused, in the scalar code or here. Branches
// of the scalar code are selects here: both sides are computed (a side not taken may divide by
// zero; its lanes are discarded).

// Two doubles in one vector register (SSE2 on x86-64, NEON on Arm; GCC and Clang). A kernel is
// a template over its lane type: Pair for two particles, double for the odd one at the end.
typedef double Pair __attribute__((vector_size(16)));

template <class V>
inline V load(const double* p) {
  V v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
template <class V>
inline void store(double* p, V v) {
  std::memcpy(p, &v, sizeof v);
}
template <class V>
inline V splat(double x) {
  return V{} + x;
}
inline double lane_sqrt(double x) { return std::sqrt(x); }
inline Pair lane_sqrt(Pair x) {
#if defined(__SSE2__)
  return __builtin_ia32_sqrtpd(x);  // correctly rounded, as std::sqrt
#else
  return Pair{std::sqrt(x[0]), std::sqrt(x[1])};
#endif
}

// Calls body.template operator()<V>(i) over all particles: Pair lanes, then a double for an
// odd count.
template <class Body>
[[gnu::always_inline]] inline void over_particles(int n, Body&& body) {
  int i = 0;
  for (; i + 1 < n; i += 2) body.template operator()<Pair>(i);
  if (i < n) body.template operator()<double>(i);
}

// The ball's rolling prediction over dt: friction on the mean (a ball at rest stays), wall
// bounces, and P = F P Fᵀ + Q for the constant-velocity F (identity, dt at (0, 2) and (1, 3)) and
// the white-acceleration Q with q4 = q dt⁴/4 on the positions, q3 = q dt³/2 across, q2 = q dt² on
// the velocities. Products by F's ones and zeros are exact, so only the dt terms round; Q's zeros
// are added too (that turns a −0 into +0, as Eigen's sum did).
struct RollingPrediction {
  double dt = 0.0, slow_down_cm_s = 0.0, q4 = 0.0, q3 = 0.0, q2 = 0.0;
  double hx = 0.0, hy = 0.0, restitution = 0.0;
};

void predict_mode(BallModeArrays& b, const RollingPrediction& k) {
  double* const m0 = b.mean(0);
  double* const m1 = b.mean(1);
  double* const m2 = b.mean(2);
  double* const m3 = b.mean(3);
  double* const p = b.cov(0);
  const std::size_t n = b.size();
  // Copies in registers: through the reference each store to the arrays could change them.
  const double dt = k.dt, slow_down_cm_s = k.slow_down_cm_s, q4 = k.q4, q3 = k.q3, q2 = k.q2;
  const double half_x = k.hx, half_y = k.hy, restitution = k.restitution;
  over_particles(b.size(), [=]<class V>(int i) {
    const V x = load<V>(m0 + i), y = load<V>(m1 + i), vx = load<V>(m2 + i), vy = load<V>(m3 + i);
    // sqrt of the sum of squares, not hypot: a ball's speed in cm/s cannot overflow the squares.
    const V speed = lane_sqrt(vx * vx + vy * vy);
    const V slower = speed - slow_down_cm_s;
    const V zero = splat<V>(0.0);
    const V new_speed = zero < slower ? slower : zero;  // std::max(0.0, slower)
    const V mean_factor = 0.5 * (speed + new_speed) / speed;
    const V ratio = new_speed / speed;
    const auto moving = speed > zero;
    V nx = moving ? x + vx * dt * mean_factor : x;
    V ny = moving ? y + vy * dt * mean_factor : y;
    V nvx = moving ? vx * ratio : vx;
    V nvy = moving ? vy * ratio : vy;
    const V hx = splat<V>(half_x), hy = splat<V>(half_y);
    const auto out_x = (nx > hx) | (nx < -hx);  // std::abs(nx) > hx, NaN not out
    const auto out_y = (ny > hy) | (ny < -hy);
    nvx = out_x ? -nvx * restitution : nvx;
    nx = out_x ? (nx < zero ? -hx : hx) : nx;
    nvy = out_y ? -nvy * restitution : nvy;
    ny = out_y ? (ny < zero ? -hy : hy) : ny;
    store(m0 + i, nx);
    store(m1 + i, ny);
    store(m2 + i, nvx);
    store(m3 + i, nvy);
    // F P's rows 0 and 1 (rows 2 and 3 are P's), column by column; then F P Fᵀ + Q.
    V t0[4], t1[4], b2[4], b3[4];
    for (int j = 0; j < 4; ++j) {
      b2[j] = load<V>(p + (2 + 4 * j) * n + i);
      b3[j] = load<V>(p + (3 + 4 * j) * n + i);
      t0[j] = load<V>(p + (0 + 4 * j) * n + i) + dt * b2[j];
      t1[j] = load<V>(p + (1 + 4 * j) * n + i) + dt * b3[j];
    }
    const auto put = [=](int e, V v) { store(p + e * n + i, v); };
    put(0, (t0[0] + dt * t0[2]) + q4);
    put(1, (t1[0] + dt * t1[2]) + 0.0);
    put(2, (b2[0] + dt * b2[2]) + q3);
    put(3, (b3[0] + dt * b3[2]) + 0.0);
    put(4, (t0[1] + dt * t0[3]) + 0.0);
    put(5, (t1[1] + dt * t1[3]) + q4);
    put(6, (b2[1] + dt * b2[3]) + 0.0);
    put(7, (b3[1] + dt * b3[3]) + q3);
    put(8, t0[2] + q3);
    put(9, t1[2] + 0.0);
    put(10, b2[2] + q2);
    put(11, b3[2] + 0.0);
    put(12, t0[3] + 0.0);
    put(13, t1[3] + q3);
    put(14, b2[3] + 0.0);
    put(15, b3[3] + q2);
  });
}

// One mode's ball detection innovations over particles (BallInnovations, same layout): z - H m,
// S = H P Hᵀ + R, det S and the squared Mahalanobis distance. The detection is at range_cm and
// bearing (cb, sb) from each particle; the measurement covariance is built at the mode's
// predicted bearing (the measured one when the prediction sits on the particle).
struct Detected {
  double range_cm = 0.0, cb = 0.0, sb = 0.0, range_var = 0.0, across_var = 0.0;
};

void innovate_mode(const BallModeArrays& b, const double* px, const double* py,
                   const double* cos_th, const double* sin_th, const Detected& z,
                   BallInnovations& out) {
  const double* const m0 = b.mean(0);
  const double* const m1 = b.mean(1);
  const double* const p = b.cov(0);
  const std::size_t n = b.size();
  const double rv = z.range_var, av = z.across_var;
  const double range_cm = z.range_cm, cb = z.cb, sb = z.sb;  // in registers, as in predict_mode
  double* const v0s = out.v0.data();
  double* const v1s = out.v1.data();
  double* const s00s = out.s00.data();
  double* const s01s = out.s01.data();
  double* const s10s = out.s10.data();
  double* const s11s = out.s11.data();
  double* const dets = out.det.data();
  double* const d2s = out.d2.data();
  over_particles(b.size(), [=]<class V>(int i) {
    const V ct = load<V>(cos_th + i), st = load<V>(sin_th + i);
    const V c = ct * cb - st * sb, s = st * cb + ct * sb;
    const V x = load<V>(px + i), y = load<V>(py + i);
    const V zx = x + range_cm * c, zy = y + range_cm * s;
    const V mx = load<V>(m0 + i), my = load<V>(m1 + i);
    const V dx = mx - x, dy = my - y;
    const V pn = lane_sqrt(dx * dx + dy * dy);
    const auto apart = pn > splat<V>(1e-9);
    const V pc = apart ? dx / pn : c, ps = apart ? dy / pn : s;
    const V r00 = pc * pc * rv + ps * ps * av;
    const V r11 = ps * ps * rv + pc * pc * av;
    const V r01 = pc * ps * (rv - av);
    const V s00 = load<V>(p + 0 * n + i) + r00;
    const V s10 = load<V>(p + 1 * n + i) + r01;
    const V s01 = load<V>(p + 4 * n + i) + r01;
    const V s11 = load<V>(p + 5 * n + i) + r11;
    const V v0 = zx - mx, v1 = zy - my;
    const V det = s00 * s11 - s10 * s01;
    const V i00 = s11 / det, i01 = -s01 / det, i10 = -s10 / det, i11 = s00 / det;
    const V w0 = i00 * v0 + i01 * v1, w1 = i10 * v0 + i11 * v1;
    store(v0s + i, v0);
    store(v1s + i, v1);
    store(s00s + i, s00);
    store(s01s + i, s01);
    store(s10s + i, s10);
    store(s11s + i, s11);
    store(dets + i, det);
    store(d2s + i, v0 * w0 + v1 * w1);
  });
}

// The Gaussian density of each innovation up to the 2π shared by all modes and particles (exp
// stays the scalar libm call: a vector exp would round differently).
void likelihoods(BallInnovations& in, int n) {
  for (int i = 0; i < n; ++i) in.lik[i] = std::exp(-0.5 * in.d2[i]) / std::sqrt(in.det[i]);
}

// The Kalman correction with gain K = P Hᵀ S⁻¹, in Eigen's operation order (S⁻¹ by its 2x2
// closed form with 1 / det, K and the updates as sums of products over the inner index).
// The symmetrisation averages each element above the diagonal with its mirror and gives both
// the one rounded average, so P leaves exactly symmetric (the diagonal is unchanged:
// 0.5 (x + x) is x).
void correct_mode(BallModeArrays& b, const BallInnovations& in) {
  double* const m = b.mean(0);
  double* const p = b.cov(0);
  const std::size_t n = b.size();
  const double* const s00s = in.s00.data();
  const double* const s01s = in.s01.data();
  const double* const s10s = in.s10.data();
  const double* const s11s = in.s11.data();
  const double* const v0s = in.v0.data();
  const double* const v1s = in.v1.data();
  over_particles(b.size(), [=]<class V>(int i) {
    const V s00 = load<V>(s00s + i), s01 = load<V>(s01s + i);
    const V s10 = load<V>(s10s + i), s11 = load<V>(s11s + i);
    const V invdet = 1.0 / (s00 * s11 - s10 * s01);
    const V si00 = s11 * invdet, si10 = -s10 * invdet, si01 = -s01 * invdet, si11 = s00 * invdet;
    V ph0[4], ph1[4], k0[4], k1[4];  // P Hᵀ = P's first two columns, and K
    for (int r = 0; r < 4; ++r) {
      ph0[r] = load<V>(p + (r + 0) * n + i);
      ph1[r] = load<V>(p + (r + 4) * n + i);
      k0[r] = ph0[r] * si00 + ph1[r] * si10;
      k1[r] = ph0[r] * si01 + ph1[r] * si11;
    }
    const V v0 = load<V>(v0s + i), v1 = load<V>(v1s + i);
    for (int r = 0; r < 4; ++r) store(m + r * n + i, load<V>(m + r * n + i) + (k0[r] * v0 + k1[r] * v1));
    V q[16];
    for (int c = 0; c < 4; ++c)
      for (int r = 0; r < 4; ++r)
        q[r + 4 * c] = load<V>(p + (r + 4 * c) * n + i) - (k0[r] * ph0[c] + k1[r] * ph1[c]);
    for (int c = 1; c < 4; ++c) {
      for (int r = 0; r < c; ++r) {
        const V mean = 0.5 * (q[r + 4 * c] + q[c + 4 * r]);
        q[r + 4 * c] = mean;
        q[c + 4 * r] = mean;
      }
    }
    for (int e = 0; e < 16; ++e) store(p + e * n + i, q[e]);
  });
}

// Adds w (P + (m - mu)(m - mu)ᵀ) to `acc`: one component of a moment match. Left to Eigen, whose
// packet code beat the element-by-element loop here.
void add_moment(Eigen::Matrix4d& acc, double w, const Eigen::Vector4d& m, const Eigen::Matrix4d& P,
                const Eigen::Vector4d& mu) {
  const Eigen::Vector4d d = m - mu;
  acc += w * (P + d * d.transpose());
}

// The IMM restart of both modes over particles, in place: the rolling mode from a_r of itself
// and 1 - a_r of the kicked one, the kicked mode from a_k of the rolling one and 1 - a_k of
// itself on top of a_k times the kick's impulse; a mode is restarted only if it has a share to
// restart. Each element is computed with the operations, in their order, of the Eigen moment
// match it replaced (m = a m1 + (1 - a) m2, P = (base + a (P1 + d1 d1ᵀ)) + (1 - a) (P2 + d2 d2ᵀ),
// base the zero matrix for the rolling mode), so results are bit for bit what they were.
void mix_modes(BallModeArrays& rolling, BallModeArrays& kicked, double* kick_prob, double p_kick,
               double p_exit, const double* impulse) {
  double* const m1 = rolling.mean(0);
  double* const m2 = kicked.mean(0);
  double* const p1 = rolling.cov(0);
  double* const p2 = kicked.cov(0);
  const std::size_t n = rolling.size();
  double kick_impulse[16];  // a copy in registers, as in predict_mode
  std::memcpy(kick_impulse, impulse, sizeof kick_impulse);
  over_particles(rolling.size(), [=]<class V>(int i) {
    const V zero = splat<V>(0.0), tiny = splat<V>(1e-300);
    const V mu_k = load<V>(kick_prob + i), mu_r = 1.0 - mu_k;
    const V to_r = mu_r * (1.0 - p_kick) + mu_k * p_exit;  // predicted rolling share
    const V to_k = 1.0 - to_r;
    const auto to_rolling = to_r > tiny;
    const auto to_kicked = to_k > tiny;
    // Of the rolling share, the part from rolling; of the kicked share, the part newly kicked.
    const V a_r = to_rolling ? mu_r * (1.0 - p_kick) / to_r : zero;
    const V a_k = to_kicked ? mu_r * p_kick / to_k : zero;
    const V b_r = 1.0 - a_r, b_k = 1.0 - a_k;
    V x1[4], x2[4], d1r[4], d2r[4], d1k[4], d2k[4];
    for (int r = 0; r < 4; ++r) {
      x1[r] = load<V>(m1 + r * n + i);
      x2[r] = load<V>(m2 + r * n + i);
      const V mr = a_r * x1[r] + b_r * x2[r];
      const V mk = a_k * x1[r] + b_k * x2[r];
      d1r[r] = x1[r] - mr;
      d2r[r] = x2[r] - mr;
      d1k[r] = x1[r] - mk;
      d2k[r] = x2[r] - mk;
      store(m1 + r * n + i, to_rolling ? mr : x1[r]);
      store(m2 + r * n + i, to_kicked ? mk : x2[r]);
    }
    for (int c = 0; c < 4; ++c) {
      for (int r = 0; r < 4; ++r) {
        const std::size_t e = r + 4 * c;
        const V q1 = load<V>(p1 + e * n + i), q2 = load<V>(p2 + e * n + i);
        const V roll = (0.0 + a_r * (q1 + d1r[r] * d1r[c])) + b_r * (q2 + d2r[r] * d2r[c]);
        const V kick = (a_k * kick_impulse[e] + a_k * (q1 + d1k[r] * d1k[c])) +
                       b_k * (q2 + d2k[r] * d2k[c]);
        store(p1 + e * n + i, to_rolling ? roll : q1);
        store(p2 + e * n + i, to_kicked ? kick : q2);
      }
    }
    store(kick_prob + i, to_k);
  });
}

}  // namespace

BallPoseFilter::BallPoseFilter(const WorldParams& world, const FilterParams& params,
                               const FieldGeometry& field, bool opponent_plays)
    : world_(world),
      params_(params),
      field_(field),
      kicking_(opponent_plays && params.ball_kick_rate_per_s > 0.0),
      our_fastest_push_cm_s_(std::hypot(world.max_forward_cm_s, world.max_sideways_cm_s) *
                             world.body_push_speed_ratio) {}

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
    reset_ball_from(*first_ball, 0.0);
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
    }
  }
  refresh_mean();
}

void BallPoseFilter::reset_ball_from(const Detection& d, double kicked_share) {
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
    if (kicking()) kick_.copy_means_from(ball_);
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
      const double vn = m(2) * fx + m(3) * fy;
      if (vn >= 0.0) return;  // already leaving the body
      // v' = e (I − 2 n nᵀ) v: the same linear map carries the velocity's covariance.
      const double e = world_.wall_restitution;
      Eigen::Matrix4d J = Eigen::Matrix4d::Identity();
      J(2, 2) = e * (1.0 - 2.0 * fx * fx);
      J(2, 3) = J(3, 2) = -2.0 * e * fx * fy;
      J(3, 3) = e * (1.0 - 2.0 * fy * fy);
      m.tail<2>() = J.block<2, 2>(2, 2) * m.tail<2>();
      P = J * P * J.transpose();
    };
    // Both modes roll alike; they differ in how they were entered (mix_modes).
    RollingPrediction rolling;
    rolling.dt = dt;
    rolling.slow_down_cm_s = world_.ball_deceleration_cm_s2 * dt;
    rolling.q4 = q4;
    rolling.q3 = q3;
    rolling.q2 = q2;
    rolling.hx = hx;
    rolling.hy = hy;
    rolling.restitution = world_.wall_restitution;
    predict_mode(ball_, rolling);
    if (kicking()) {
      // Each particle's modes: prediction, the bounce off its body, then their restart; passes
      // over all particles in turn do the same operations per particle as one pass of all.
      predict_mode(kick_, rolling);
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
      const ModeMixing mixing = mode_mixing(dt);
      mix_modes(ball_, kick_, kick_prob_.data(), mixing.p_kick, mixing.p_exit, mixing.impulse);
    }
  }
  pending_ = {};
  pending_dist_cm_ = pending_turn_rad_ = pending_dt_s_ = 0.0;
}

BallPoseFilter::ModeMixing BallPoseFilter::mode_mixing(double dt_s) const {
  // The interacting-multiple-model step over dt_s: a rolling ball is kicked at the kick rate (its
  // velocity gets the kick's prior, the position the displacement of a kick at a uniform moment
  // within dt_s), a kicked ball is taken for a rolling one again at the exit rate; each mode then
  // restarts from the mixture of what flows into it, moment-matched (mix_modes).
  ModeMixing m;
  m.p_kick = kick_possible_ ? 1.0 - std::exp(-params_.ball_kick_rate_per_s * dt_s) : 0.0;
  m.p_exit = 1.0 - std::exp(-params_.ball_kicked_mode_exit_rate_per_s * dt_s);
  const double kv = params_.ball_kick_velocity_sd_cm_s * params_.ball_kick_velocity_sd_cm_s;
  m.impulse[0] = m.impulse[5] = kv * dt_s * dt_s / 3.0;
  m.impulse[8] = m.impulse[2] = m.impulse[13] = m.impulse[7] = kv * dt_s / 2.0;
  m.impulse[10] = m.impulse[15] = kv;
  return m;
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
  // particle's pose puts it) in the frame it does: a deferred prediction would carry the mean
  // estimate through the robot while the ball, close in front, goes unseen.
  if (kicking() && !ball_held_ &&
      mean_ball_velocity_.squared_norm() > our_fastest_push_cm_s_ * our_fastest_push_cm_s_)
    useful = true;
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
  Detected z;
  z.range_cm = d.range_cm;
  z.range_var = world_.ball_range_variance_cm2 + world_.ball_range_variance_per_cm * d.range_cm;
  const double across_sd = d.range_cm * world_.ball_bearing_sd_rad;
  z.across_var = across_sd * across_sd;
  z.cb = std::cos(d.bearing_rad);
  z.sb = std::sin(d.bearing_rad);
  innov_.resize(n);
  innovate_mode(ball_, x_.data(), y_.data(), cos_th_.data(), sin_th_.data(), z, innov_);
  if (with_kicked_mode) {
    kick_innov_.resize(n);
    innovate_mode(kick_, x_.data(), y_.data(), cos_th_.data(), sin_th_.data(), z, kick_innov_);
  }
  // The gate reads normalised weights: a landmark update earlier in this frame leaves them
  // unnormalised, and the raw sum Σ wᵢ d²ᵢ then gated on their scale, not on the ball.
  double weighted_d2 = 0.0, weight_sum = 0.0;
  for (int i = 0; i < n; ++i) {
    double d2 = innov_.d2[i];
    if (with_kicked_mode) {
      // A detection either mode explains is not an outlier, but only a mode the particle believes
      // in counts: one with a negligible share keeps growing its covariance unchecked (no kick
      // expected, or every detection went against it) and would widen the gate for every outlier.
      const double kicked_share = kick_prob_[i];
      if (kicked_share >= kGateMinModeShare) d2 = std::min(d2, kick_innov_.d2[i]);
      if (1.0 - kicked_share < kGateMinModeShare) d2 = kick_innov_.d2[i];
    }
    weighted_d2 += w_[i] * d2;
    weight_sum += w_[i];
  }
  if (!(weight_sum > 0.0) || weighted_d2 > params_.ball_gate_chi2 * weight_sum) {
    // An outlier, or a ball no mode expected there: after repeated rejections re-acquire it,
    // likely kicked (with the kicked mode) since it is not where it was.
    if (++ball_rejections_ >= params_.ball_reacquire_after_rejections)
      reset_ball_from(d, with_kicked_mode ? 0.5 : 0.0);
    return;
  }
  ball_rejections_ = 0;
  likelihoods(innov_, n);
  correct_mode(ball_, innov_);
  if (!with_kicked_mode) {
    for (int i = 0; i < n; ++i) w_[i] *= innov_.lik[i] + 1e-300;
    return;
  }
  likelihoods(kick_innov_, n);
  correct_mode(kick_, kick_innov_);
  for (int i = 0; i < n; ++i) {
    const double pr = (1.0 - kick_prob_[i]) * innov_.lik[i];
    const double pk = kick_prob_[i] * kick_innov_.lik[i];
    const double total = pr + pk;
    if (total > 0.0) kick_prob_[i] = pk / total;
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
  double bx = 0, by = 0, bvx = 0, bvy = 0;
  for (int i = 0; i < particle_count(); ++i) {
    const double w = w_[i];
    mx += w * x_[i];
    my += w * y_[i];
    mc += w * cos_th_[i];
    ms += w * sin_th_[i];
    // The estimate follows each particle's more probable mode: a resting ball's estimate is not
    // stirred by the small kicked share every detection keeps (it did stir the approach: legs
    // touched the ball twice as often), and a believed kick shows its full speed at once.
    const BallModeArrays& b = kicking() && kick_prob_[i] > 0.5 ? kick_ : ball_;
    bx += w * b.mean(0)[i];
    by += w * b.mean(1)[i];
    bvx += w * b.mean(2)[i];
    bvy += w * b.mean(3)[i];
  }
  mean_pose_ = {mx, my, std::atan2(ms, mc)};
  mean_ball_ = {bx, by};
  mean_ball_velocity_ = {bvx, bvy};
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
  for (BallModeArrays* mode : {&ball_, &kick_}) {
    for (int i = 0; i < mode->size(); ++i) {
      mode->cov(0)[i] += v;
      mode->cov(5)[i] += v;
    }
  }
}

Eigen::Vector4d BallPoseFilter::ball_mean(int i) const {
  if (!kicking()) return ball_.mean_of(i);
  return (1.0 - kick_prob_[i]) * ball_.mean_of(i) + kick_prob_[i] * kick_.mean_of(i);
}

Eigen::Matrix4d BallPoseFilter::ball_cov(int i) const {
  if (!kicking()) return ball_.cov_of(i);
  const Eigen::Vector4d mu = ball_mean(i);
  Eigen::Matrix4d P = Eigen::Matrix4d::Zero();
  add_moment(P, 1.0 - kick_prob_[i], ball_.mean_of(i), ball_.cov_of(i), mu);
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
      add(w_[i] * (1.0 - kick_prob_[i]), ball_, i);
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
