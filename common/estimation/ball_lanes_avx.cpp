// ball_lanes.hpp's kernels four particles at a time, compiled with -mavx (CMakeLists.txt) and
// called only where the CPU has AVX (BallPoseFilter checks).
#include "estimation/ball_lanes_kernels.hpp"

namespace activesense::lanes::avx {

void predict_mode(ModeLanes mode, const RollingPrediction& k) { predict_over<Quad>(mode, k); }
void innovate_mode(ModeLanes mode, PoseLanes pose, const Detected& z, InnovationLanes out) {
  innovate_over<Quad>(mode, pose, z, out);
}
void correct_mode(ModeLanes mode, InnovationLanes in) { correct_over<Quad>(mode, in); }
void mix_modes(ModeLanes rest, ModeLanes rolling, ModeLanes kicked, double* rest_prob,
               double* kick_prob, const ModeTransitions& t) {
  mix_over<Quad>(rest, rolling, kicked, rest_prob, kick_prob, t);
}

}  // namespace activesense::lanes::avx
