// ball_lanes.hpp's kernels two particles at a time (the portable path), and the choice of width.
#include "estimation/ball_lanes_kernels.hpp"

namespace activesense::lanes::sse2 {

void predict_mode(ModeLanes mode, const RollingPrediction& k) { predict_over<Pair>(mode, k); }
void innovate_mode(ModeLanes mode, PoseLanes pose, const Detected& z, InnovationLanes out) {
  innovate_over<Pair>(mode, pose, z, out);
}
void correct_mode(ModeLanes mode, InnovationLanes in) { correct_over<Pair>(mode, in); }
void mix_modes(ModeLanes rest, ModeLanes rolling, ModeLanes kicked, double* rest_prob,
               double* kick_prob, const ModeTransitions& t) {
  mix_over<Pair>(rest, rolling, kicked, rest_prob, kick_prob, t);
}

}  // namespace activesense::lanes::sse2

namespace activesense::lanes {

bool avx_available() {
#if ACTIVESENSE_AVX_LANES
  return __builtin_cpu_supports("avx");
#else
  return false;
#endif
}

// `avx` is only ever true where avx_available() was (BallPoseFilter::set_avx_lanes, the tests).
#if ACTIVESENSE_AVX_LANES
#define ACTIVESENSE_AT_WIDTH(avx, call) \
  do {                                  \
    if (avx) return avx::call;          \
    return sse2::call;                  \
  } while (false)
#else
#define ACTIVESENSE_AT_WIDTH(avx, call) \
  do {                                  \
    (void)(avx);                        \
    return sse2::call;                  \
  } while (false)
#endif

void predict_mode(bool avx, ModeLanes mode, const RollingPrediction& k) {
  ACTIVESENSE_AT_WIDTH(avx, predict_mode(mode, k));
}
void innovate_mode(bool avx, ModeLanes mode, PoseLanes pose, const Detected& z,
                   InnovationLanes out) {
  ACTIVESENSE_AT_WIDTH(avx, innovate_mode(mode, pose, z, out));
}
void correct_mode(bool avx, ModeLanes mode, InnovationLanes in) {
  ACTIVESENSE_AT_WIDTH(avx, correct_mode(mode, in));
}
void mix_modes(bool avx, ModeLanes rest, ModeLanes rolling, ModeLanes kicked, double* rest_prob,
               double* kick_prob, const ModeTransitions& t) {
  ACTIVESENSE_AT_WIDTH(avx, mix_modes(rest, rolling, kicked, rest_prob, kick_prob, t));
}

#undef ACTIVESENSE_AT_WIDTH

}  // namespace activesense::lanes
