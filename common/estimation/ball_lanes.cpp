// ball_lanes.hpp's kernels two particles at a time: the portable path.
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
