// The simulated RoboCup world of docs/simulator.md: plain state structs, the field
// geometry, and one step(World&, Commands, Rng&) per 30 Hz camera frame that moves the robot (with
// biased, noisy odometry), its head, the ball and the opponent, and returns what the camera saw.
// Knows nothing of estimation or control. Not thread-safe per World; separate Worlds are
// independent.
#pragma once

#include <array>
#include <cstdint>
#include <limits>

#include "geometry/geometry.hpp"
#include "random/rng.hpp"
#include "sim/params.hpp"
#include "sim/start_placement.hpp"
#include "status/result.hpp"

namespace activesense {

// Things the camera can report. Markers are numbered as the sensing actions 1..6 number them.
enum class ObjectId : std::uint8_t {
  kBall = 0,
  kMarker0,
  kMarker1,
  kMarker2,
  kMarker3,
  kMarker4,
  kMarker5,
  kTargetGoal,
  kOwnGoal,
  kOpponent,
};
inline constexpr int kLandmarkCount = 8;  // six markers and two goals
inline int landmark_index(ObjectId id) { return static_cast<int>(id) - 1; }
inline ObjectId landmark_object(int index) { return static_cast<ObjectId>(index + 1); }
inline bool is_landmark(ObjectId id) { return id != ObjectId::kBall && id != ObjectId::kOpponent; }

// Positions of the fixed landmarks derived from the parameters.
struct FieldGeometry {
  std::array<Vec2, kLandmarkCount> landmark_cm{};  // markers 0..5, target goal, own goal
  Vec2 target_goal_centre_cm() const { return landmark_cm[6]; }
};
FieldGeometry make_field_geometry(const WorldParams& params);

struct OdometryBias {
  double heading_drift_rad_per_m = 0.0;
  double translation_scale = 1.0;
  double turn_scale = 1.0;
};

struct RobotState {
  Pose pose;
  Pose velocity;  // robot frame: cm/s ahead, cm/s left, rad/s
  double pan_rad = 0.0;
  double pan_velocity_rad_s = 0.0;
  double tilt_rad = 0.0;
};

struct BallState {
  Vec2 position_cm;
  Vec2 velocity_cm_s;
  bool held = false;
  // Rolling from the opponent's kick (bounces included) and not yet moved by our robot: while it
  // is faster than our robot can push a ball, meeting our body is a collision (a bounce), not our
  // failed grab. Cleared at rest, at a grab, a grab's nudge or a push of our body.
  bool kicked_by_opponent = false;
  // Still inside the opponent's body disc after its kick: its own body does not stop the ball.
  bool leaving_opponent = false;
};

struct OpponentState {
  bool present = false;
  Pose pose;
  bool has_kicked = false;  // the paper's opponent kicks once; afterwards it stands still
};

struct World {
  RobotState robot;
  BallState ball;
  OpponentState opponent;
  OdometryBias bias;
  std::int64_t frame = 0;
};

enum class MotionRequest : std::uint8_t { kNone, kGrab, kKickStraight, kKickLeft, kKickRight };

struct Commands {
  Pose walk_velocity;  // robot frame: cm/s ahead, cm/s left, rad/s
  double target_pan_rad = 0.0;
  double tilt_rad = 0.0;
  bool head_tracks_ball = false;  // landmarks are hidden while tracking a near ball
  MotionRequest request = MotionRequest::kNone;
};

struct Detection {
  ObjectId object = ObjectId::kBall;
  double range_cm = 0.0;
  double bearing_rad = 0.0;     // relative to the robot's body heading (the pan is known)
  bool false_positive = false;  // ground truth for tests and traces; the estimator ignores it
};

struct FrameObservation {
  Pose odometry;  // what the legs report for this frame, robot frame at its start
  double pan_rad = 0.0;
  bool blurred = false;
  int detection_count = 0;
  std::array<Detection, 12> detections{};
  // The ball lay in the view behind the opponent's body and the opponent was detected in this
  // frame. Decided from the world's truth (where the ball really is), so it is the simulator's
  // verdict, not the robot's knowledge: the episode's lost-ball rule reads it (a look the
  // opponent blocked is not a blind look), the estimator never does.
  bool ball_hidden_by_opponent = false;
};

enum class FrameEvent : std::uint8_t {
  kNone,
  kLegsTouchedBall,
  kGrabbed,
  kGrabMissed,
  kKicked,
  kKickFailed,
};

struct FrameResult {
  FrameObservation observation;
  FrameEvent event = FrameEvent::kNone;
  Vec2 kick_velocity_cm_s;  // with kKicked
  // Ground truth for tests and traces: the opponent kicked in this frame; a ball the opponent
  // kicked met our robot's body in this frame (and bounced off it).
  bool opponent_kicked = false;
  bool opponent_ball_hit_robot = false;
};

// Draws a start state as the spec says: robot and ball uniform with clearances, bias per episode.
// With a placement, robot and ball are put there instead; everything else (odometry bias, the
// opponent) is drawn as usual, from the same random numbers. Fails, naming the fields, when no
// placement is found in kMaxStartPlacementTries draws.
Result<World> make_start_world(const WorldParams& params, bool with_opponent, Rng& rng,
                               const StartPlacement* placement = nullptr);

// Advances the world by one camera frame.
FrameResult step(World& world, const WorldParams& params, const FieldGeometry& field,
                 const Commands& commands, Rng& rng);

// The camera's view: which objects are inside the field of view for a given true state (no
// detection noise). Exposed for tests and for predicting what a sensing action would show.
bool object_in_view(const World& world, const WorldParams& params, Vec2 object_cm, double low_cm,
                    double high_cm);

// Where a kicked ball ends: a goal, or a miss with the distance along the target goal line from
// the nearer post of the straight-line path's crossing (infinite when the ball never reaches it).
struct KickResult {
  bool goal = false;
  double miss_distance_cm = std::numeric_limits<double>::infinity();
};
// With an opponent, the ball meets its body on the way as it meets a wall (a kick into the
// opponent bounces off it); the miss distance stays the spec's straight-line one.
KickResult roll_kicked_ball(Vec2 position_cm, Vec2 velocity_cm_s, const WorldParams& params,
                            const OpponentState* opponent = nullptr);

// One frame of free ball motion (rolling friction, wall bounces); returns +1 when the ball enters
// the target goal, -1 when it enters the own goal, 0 otherwise.
int roll_ball(BallState& ball, const WorldParams& params, double dt_s);

}  // namespace activesense
