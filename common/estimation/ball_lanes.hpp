// The ball filter's per-particle algebra as kernels over particles (BallModeArrays' layout: a
// mode's component k of particle i at data[k * n + i], its mean's four components first, then
// its covariance's sixteen in column-major order), two particles per vector with SSE2 and four
// with AVX where the CPU has it; both give the same bits. Plain aggregates and pointers only: the
// AVX translation unit shares no inline code with the rest (ball_lanes_kernels.hpp).
#pragma once

namespace activesense::lanes {

struct ModeLanes {
  double* data;
  int n;
};
struct PoseLanes {
  const double *x, *y, *cos_th, *sin_th;
};
// One mode's ball detection innovations over particles: z - H m, S = H P Hᵀ + R, det S and the
// squared Mahalanobis distance, particle i at [i].
struct InnovationLanes {
  double *v0, *v1, *s00, *s01, *s10, *s11, *det, *d2;
};
// The rolling prediction over dt: friction (slow_down_cm_s), the walls at ±hx, ±hy with their
// restitution, the white-acceleration noise q dt⁴/4, q dt³/2, q dt².
struct RollingPrediction {
  double dt, slow_down_cm_s, q4, q3, q2, hx, hy, restitution;
};
// A ball detection at range_cm and bearing (cb, sb) in the robot frame, with its measurement
// variances along and across the line of sight.
struct Detected {
  double range_cm, cb, sb, range_var, across_var;
};
// The interacting-multiple-model step's transition probabilities over dt between the ball-motion
// modes at rest, rolling and kicked (filter.hpp), and what entering a mode adds to the covariance:
// a kick's impulse (column-major) to a ball kicked from rest or rolling, a push's to a ball set
// rolling from rest (each a velocity prior, and the position spread of its coming at a uniform
// moment within dt).
struct ModeTransitions {
  double p_kick;  // at rest or rolling → kicked
  double p_push;  // at rest → rolling
  double p_stop;  // rolling → at rest
  double p_exit;  // kicked → rolling
  double kick_impulse[16];
  double push_impulse[16];
};

// The kernels two particles at a time (SSE2, or NEON; the portable path)...
namespace sse2 {
void predict_mode(ModeLanes mode, const RollingPrediction& k);
void innovate_mode(ModeLanes mode, PoseLanes pose, const Detected& z, InnovationLanes out);
void correct_mode(ModeLanes mode, InnovationLanes in);
void mix_modes(ModeLanes rest, ModeLanes rolling, ModeLanes kicked, double* rest_prob,
               double* kick_prob, const ModeTransitions& t);
}  // namespace sse2
// ... and four at a time: defined only where the build compiles them (ACTIVESENSE_AVX_LANES), to be
// called only where the CPU has AVX.
namespace avx {
void predict_mode(ModeLanes mode, const RollingPrediction& k);
void innovate_mode(ModeLanes mode, PoseLanes pose, const Detected& z, InnovationLanes out);
void correct_mode(ModeLanes mode, InnovationLanes in);
void mix_modes(ModeLanes rest, ModeLanes rolling, ModeLanes kicked, double* rest_prob,
               double* kick_prob, const ModeTransitions& t);
}  // namespace avx

// The kernels at a chosen width: four particles at a time where `avx` is asked for and available
// (the build compiled the AVX kernels and the CPU has AVX), else two; both give the same bits.
bool avx_available();
void predict_mode(bool avx, ModeLanes mode, const RollingPrediction& k);
void innovate_mode(bool avx, ModeLanes mode, PoseLanes pose, const Detected& z,
                   InnovationLanes out);
void correct_mode(bool avx, ModeLanes mode, InnovationLanes in);
void mix_modes(bool avx, ModeLanes rest, ModeLanes rolling, ModeLanes kicked, double* rest_prob,
               double* kick_prob, const ModeTransitions& t);

}  // namespace activesense::lanes
