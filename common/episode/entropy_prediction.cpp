// One-step entropy predictions for the greedy baseline; see entropy_prediction.hpp.
#include "episode/entropy_prediction.hpp"

#include <cmath>

#include "control/controllers.hpp"

namespace activesense {

EntropyPredictions predict_entropies(const BallPoseFilter& filter, const Entropies& now,
                                     const FieldGeometry& field, const WorldParams& world,
                                     Rng& rng) {
  EntropyPredictions out;
  const Estimate est = filter.estimate();
  for (int a = 0; a < kSensingActionCount; ++a) {
    const SensingAction action = action_at(a);
    out[a] = {now.robot, now.ball, now.goal_bearing};
    if (action == SensingAction::kLookAtBall && est.ball_held) continue;
    const HeadCommand head = head_command(action, est, field, world);
    const Vec2 rel = to_robot_frame(est.pose, object_position(action, est, field));
    const double range = rel.norm();
    const bool in_view =
        range > world.min_range_cm && range < world.max_range_cm &&
        std::abs(wrap_angle(rel.angle() - head.pan_rad)) < world.camera_hfov_rad / 2.0;
    if (!in_view) continue;
    BallPoseFilter after = filter;
    FrameObservation obs;
    obs.pan_rad = head.pan_rad;
    obs.detection_count = 1;
    obs.detections[0] =
        Detection{action == SensingAction::kLookAtBall ? ObjectId::kBall : landmark_object(a - 1),
                  range, rel.angle(), false};
    after.update(obs, rng);
    const Entropies h = after.entropies(rng);
    out[a] = {h.robot, h.ball, h.goal_bearing};
  }
  return out;
}

}  // namespace activesense
