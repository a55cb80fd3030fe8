// The fixed controllers of the paper (not learned): the head controller points the camera at the
// most likely position of the object a sensing action names; the motion controller walks to one of
// three docking spots around the estimated ball (straight kick, left or right head kick), grabs
// once the estimated ball has settled in the grab window and kicks toward the estimated goal. Both
// read only the estimator's output. A MotionController keeps per-episode state; not thread-safe.
#pragma once

#include <array>

#include "control/control_params.hpp"
#include "estimation/filter.hpp"
#include "policy/augmented_state.hpp"
#include "sim/world.hpp"

namespace activesense {

enum class KickType : std::uint8_t { kStraight, kLeft, kRight };

struct HeadCommand {
  double pan_rad = 0.0;
  double tilt_rad = 0.0;
  bool tracks_ball = false;
};

// Where the object of a sensing action is, field coordinates: the estimated ball or a landmark.
Vec2 object_position(SensingAction action, const Estimate& e, const FieldGeometry& field);

// Where each of the nine sensing actions would point the head (clamped to the pan range).
std::array<double, kSensingActionCount> target_pans(const Estimate& e, const FieldGeometry& field,
                                                    const WorldParams& world);
HeadCommand head_command(SensingAction action, const Estimate& e, const FieldGeometry& field,
                         const WorldParams& world);

// The pan a frame from now may take, from where the head is: while the head tracks the ball and the
// aim lies within kHeadPaceWithinHalfView of the half field of view, under the blur limit (so
// every frame sees the ball); else as the command says (landmark looks turn at full speed).
inline constexpr double kHeadPaceFractionOfBlurLimit = 0.95;
inline constexpr double kHeadPaceWithinHalfView = 0.8;
HeadCommand pace_head(HeadCommand aim, double current_pan_rad, const WorldParams& world);

class MotionController {
 public:
  MotionController(const WorldParams& world, const ControlParams& params,
                   const FieldGeometry& field);
  void reset();
  // One frame: the walk velocity and a grab or kick request.
  void command(const Estimate& e, Commands& out);
  // What the world said about the last request.
  void on_event(FrameEvent event);
  bool holding() const { return holding_; }

 private:
  const WorldParams& world_;
  ControlParams p_;
  FieldGeometry field_;
  bool dock_fixed_ = false;
  KickType dock_ = KickType::kStraight;
  int settled_frames_ = 0;
  bool holding_ = false;
  int hold_frames_ = 0;
  int turn_sign_ = 0;    // committed turn direction while the heading error is large
  int detour_side_ = 0;  // committed side for walking around the ball (+1 left of the path)
  int back_off_frames_ = 0;
};

}  // namespace activesense
