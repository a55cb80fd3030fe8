// The bodies of ball_lanes.hpp's kernels, templates over the lane type, for the translation
// units that instantiate them: ball_lanes.cpp with SSE2 pairs, ball_lanes_avx.cpp (compiled with
// -mavx) with AVX quads. Each lane does exactly the operations, in exactly the order, of the Eigen
// expressions they replaced (`F * P * F.transpose() + Q`, the Kalman gain `P Hᵀ S⁻¹` with Eigen's
// 2x2 inverse, `S.determinant()`, `v.dot(Sinv * v)`, the moment match), so results stay bit for
// bit what they were (bench_episode's fingerprint) at either width; mix_over, which carries a
// third mode since the at-rest mode, is checked against a plain Eigen IMM instead
// (tests/estimation/ball_modes_mix_test.cpp). No multiply-add is fused:
// the project builds without -march, -mavx does not enable FMA, and both files are compiled with
// -ffp-contract=off. Branches of the scalar code are selects here: both sides are computed (a side
// not taken may divide by zero; its lanes are discarded). Everything has internal linkage on
// purpose: an inline function with external linkage compiled in both files would be one symbol,
// and the linker could hand the AVX copy to a machine without AVX.
#pragma once

#include <cstddef>
#include <cstring>

#include "estimation/ball_lanes.hpp"

namespace activesense::lanes {
namespace {  // internal linkage, see above

// Two doubles in one vector register (SSE2 on x86-64, NEON on Arm; GCC and Clang), four with
// AVX. A kernel is a template over its widest lane type (Pair, or Quad where compiled with AVX);
// the particles short of a full lane at the end run as a Pair and then a double.
typedef double Pair __attribute__((vector_size(16)));
typedef double Quad __attribute__((vector_size(32)));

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
// Correctly rounded square roots, as std::sqrt (the vector instructions; lane by lane elsewhere).
inline double lane_sqrt(double x) { return __builtin_sqrt(x); }
inline Pair lane_sqrt(Pair x) {
#if defined(__SSE2__)
  return __builtin_ia32_sqrtpd(x);
#else
  return Pair{__builtin_sqrt(x[0]), __builtin_sqrt(x[1])};
#endif
}
#if defined(__AVX__)
inline Quad lane_sqrt(Quad x) { return __builtin_ia32_sqrtpd256(x); }
#endif

inline double* mean_of(ModeLanes b, int k) { return b.data + static_cast<std::size_t>(k) * b.n; }
inline double* cov_of(ModeLanes b, int e) { return mean_of(b, 4 + e); }

// Calls body.template operator()<V>(i) over all particles, i the first of V's lanes.
template <class Wide, class Body>
[[gnu::always_inline]] inline void over_particles(int n, Body&& body) {
  constexpr int width = sizeof(Wide) / sizeof(double);
  int i = 0;
  for (; i + width <= n; i += width) body.template operator()<Wide>(i);
  if constexpr (width > 2) {
    for (; i + 2 <= n; i += 2) body.template operator()<Pair>(i);
  }
  for (; i < n; ++i) body.template operator()<double>(i);
}

// The ball's rolling prediction over dt: friction on the mean (a ball at rest stays), wall
// bounces, and P = F P Fᵀ + Q for the constant-velocity F (identity, dt at (0, 2) and (1, 3)) and
// the white-acceleration Q with q4 = q dt⁴/4 on the positions, q3 = q dt³/2 across, q2 = q dt² on
// the velocities. Products by F's ones and zeros are exact, so only the dt terms round; Q's zeros
// are added too (that turns a −0 into +0, as Eigen's sum did).

template <class Wide>
void predict_over(ModeLanes b, const RollingPrediction& k) {
  double* const m0 = mean_of(b, 0);
  double* const m1 = mean_of(b, 1);
  double* const m2 = mean_of(b, 2);
  double* const m3 = mean_of(b, 3);
  double* const p = cov_of(b, 0);
  const std::size_t n = b.n;
  // Copies in registers: through the reference each store to the arrays could change them.
  const double dt = k.dt, slow_down_cm_s = k.slow_down_cm_s, q4 = k.q4, q3 = k.q3, q2 = k.q2;
  const double half_x = k.hx, half_y = k.hy, restitution = k.restitution;
  over_particles<Wide>(b.n, [=]<class V>(int i) {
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

template <class Wide>
void innovate_over(ModeLanes b, PoseLanes pose, const Detected& z, InnovationLanes out) {
  const double* const px = pose.x;
  const double* const py = pose.y;
  const double* const cos_th = pose.cos_th;
  const double* const sin_th = pose.sin_th;
  const double* const m0 = mean_of(b, 0);
  const double* const m1 = mean_of(b, 1);
  const double* const p = cov_of(b, 0);
  const std::size_t n = b.n;
  const double rv = z.range_var, av = z.across_var;
  const double range_cm = z.range_cm, cb = z.cb, sb = z.sb;  // in registers, as in predict_mode
  double* const v0s = out.v0;
  double* const v1s = out.v1;
  double* const s00s = out.s00;
  double* const s01s = out.s01;
  double* const s10s = out.s10;
  double* const s11s = out.s11;
  double* const dets = out.det;
  double* const d2s = out.d2;
  over_particles<Wide>(b.n, [=]<class V>(int i) {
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

// The Kalman correction with gain K = P Hᵀ S⁻¹, in Eigen's operation order (S⁻¹ by its 2x2
// closed form with 1 / det, K and the updates as sums of products over the inner index).
// The symmetrisation averages each element above the diagonal with its mirror and gives both
// the one rounded average, so P leaves exactly symmetric (the diagonal is unchanged:
// 0.5 (x + x) is x).
template <class Wide>
void correct_over(ModeLanes b, InnovationLanes in) {
  double* const m = mean_of(b, 0);
  double* const p = cov_of(b, 0);
  const std::size_t n = b.n;
  const double* const s00s = in.s00;
  const double* const s01s = in.s01;
  const double* const s10s = in.s10;
  const double* const s11s = in.s11;
  const double* const v0s = in.v0;
  const double* const v1s = in.v1;
  over_particles<Wide>(b.n, [=]<class V>(int i) {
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
    for (int r = 0; r < 4; ++r)
      store(m + r * n + i, load<V>(m + r * n + i) + (k0[r] * v0 + k1[r] * v1));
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

// The IMM restart of the three ball-motion modes over particles, in place (ModeTransitions):
// each mode restarts from the moment-matched mixture of what flows into it, a mode only if it has
// a share to restart. A ball entering "at rest" keeps its position and has velocity exactly 0
// (the position block of the covariance only); one set rolling from rest gets the push's impulse;
// one kicked from rest or rolling the kick's. Each element is a sum over the source
// modes in a fixed order (rest, rolling, kicked) of share × (P + entry + d dᵀ), so both widths
// give the same bits.
template <class Wide>
void mix_over(ModeLanes rest, ModeLanes rolling, ModeLanes kicked, double* rest_prob,
              double* kick_prob, const ModeTransitions& t) {
  double* const ms = mean_of(rest, 0);
  double* const mr = mean_of(rolling, 0);
  double* const mk = mean_of(kicked, 0);
  double* const ps = cov_of(rest, 0);
  double* const pr = cov_of(rolling, 0);
  double* const pk = cov_of(kicked, 0);
  const std::size_t n = rolling.n;
  // Copies in registers, as in predict_mode.
  double kick_impulse[16], push_impulse[16];
  std::memcpy(kick_impulse, t.kick_impulse, sizeof kick_impulse);
  std::memcpy(push_impulse, t.push_impulse, sizeof push_impulse);
  const double p_kick = t.p_kick, p_exit = t.p_exit;
  const double stay_unkicked = 1.0 - p_kick;
  const double rest_to_rest = stay_unkicked * (1.0 - t.p_push);
  const double rest_to_rolling = stay_unkicked * t.p_push;
  const double rolling_to_rest = stay_unkicked * t.p_stop;
  const double rolling_to_rolling = stay_unkicked * (1.0 - t.p_stop);
  over_particles<Wide>(rolling.n, [=]<class V>(int i) {
    const V zero = splat<V>(0.0), tiny = splat<V>(1e-300);
    const V mu_s = load<V>(rest_prob + i), mu_k = load<V>(kick_prob + i);
    const V mu_r0 = (1.0 - mu_s) - mu_k;
    const V mu_r = zero < mu_r0 ? mu_r0 : zero;  // rounding may leave it a hair below 0
    // What flows from each mode into each, and each mode's predicted share.
    const V f_ss = mu_s * rest_to_rest, f_sr = mu_s * rest_to_rolling, f_sk = mu_s * p_kick;
    const V f_rs = mu_r * rolling_to_rest, f_rr = mu_r * rolling_to_rolling, f_rk = mu_r * p_kick;
    const V f_kr = mu_k * p_exit, f_kk = mu_k * (1.0 - p_exit);
    const V c_s = f_ss + f_rs, c_r = (f_sr + f_rr) + f_kr, c_k = (f_sk + f_rk) + f_kk;
    const auto live_s = c_s > tiny, live_r = c_r > tiny, live_k = c_k > tiny;
    // Of each mode's share, the part from each source (a lane without a share divides by 0;
    // its lanes are discarded).
    const V a_ss = f_ss / c_s, a_rs = f_rs / c_s;
    const V a_sr = f_sr / c_r, a_rr = f_rr / c_r, a_kr = f_kr / c_r;
    const V a_sk = f_sk / c_k, a_rk = f_rk / c_k, a_kk = f_kk / c_k;
    V xs[4], xr[4], xk[4], ns[4], nr[4], nk[4];
    for (int r = 0; r < 4; ++r) {
      xs[r] = load<V>(ms + r * n + i);
      xr[r] = load<V>(mr + r * n + i);
      xk[r] = load<V>(mk + r * n + i);
      ns[r] = r < 2 ? a_ss * xs[r] + a_rs * xr[r] : zero;
      nr[r] = (a_sr * xs[r] + a_rr * xr[r]) + a_kr * xk[r];
      nk[r] = (a_sk * xs[r] + a_rk * xr[r]) + a_kk * xk[r];
    }
    // The deviations from each restarted mean; the rest's velocity is 0, so its deviations in
    // velocity are the other modes' velocities, which do not enter its position block.
    V dss[2], drs[2], dsr[4], drr[4], dkr[4], dsk[4], drk[4], dkk[4];
    for (int r = 0; r < 4; ++r) {
      if (r < 2) {
        dss[r] = xs[r] - ns[r];
        drs[r] = xr[r] - ns[r];
      }
      dsr[r] = xs[r] - nr[r];
      drr[r] = xr[r] - nr[r];
      dkr[r] = xk[r] - nr[r];
      dsk[r] = xs[r] - nk[r];
      drk[r] = xr[r] - nk[r];
      dkk[r] = xk[r] - nk[r];
    }
    for (int r = 0; r < 4; ++r) {
      store(ms + r * n + i, live_s ? ns[r] : xs[r]);
      store(mr + r * n + i, live_r ? nr[r] : xr[r]);
      store(mk + r * n + i, live_k ? nk[r] : xk[r]);
    }
    for (int c = 0; c < 4; ++c) {
      for (int r = 0; r < 4; ++r) {
        const std::size_t e = r + 4 * c;
        const V qs = load<V>(ps + e * n + i), qr = load<V>(pr + e * n + i);
        const V qk = load<V>(pk + e * n + i);
        const V s_rest =
            (r < 2 && c < 2) ? a_ss * (qs + dss[r] * dss[c]) + a_rs * (qr + drs[r] * drs[c]) : zero;
        const double push = push_impulse[e];
        const V s_roll = (a_sr * ((qs + push) + dsr[r] * dsr[c]) + a_rr * (qr + drr[r] * drr[c])) +
                         a_kr * (qk + dkr[r] * dkr[c]);
        const double kick = kick_impulse[e];
        const V s_kick =
            (a_sk * ((qs + kick) + dsk[r] * dsk[c]) + a_rk * ((qr + kick) + drk[r] * drk[c])) +
            a_kk * (qk + dkk[r] * dkk[c]);
        store(ps + e * n + i, live_s ? s_rest : qs);
        store(pr + e * n + i, live_r ? s_roll : qr);
        store(pk + e * n + i, live_k ? s_kick : qk);
      }
    }
    store(rest_prob + i, c_s);
    store(kick_prob + i, c_k);
  });
}

}  // namespace
}  // namespace activesense::lanes
