// The premise test's kick trial, shared by tests/estimation/kick_tracking_test.cpp and
// bench/kick_trace.cpp so both read the same trials: a robot walks to a resting ball while an
// opponent standing at it kicks it after 1 s, the head on the ball (`watch`) or on the target goal
// during the kick; and Bayesian reference observers of the same detections under the filter's own
// kick prior (FilterParams' rate and velocity sd), to compare the filter's v_b with, and the same
// reference frame by frame with the filter's approximations added one at a time
// (KickModelObserver, read by bench/kick_trace --variants). Not thread-safe per object;
// run_kick_trial is a pure function of its seed.
#pragma once

#include <Eigen/Dense>
#include <cstdint>
#include <functional>
#include <vector>

#include "estimation/filter.hpp"
#include "estimation/opponent_view.hpp"
#include "sim/world.hpp"

namespace activesense {

// What a reference observer makes of a kick so far: the posterior probability that the ball has
// been kicked, the posterior mean velocity given that it has, and the test's "seen" reading of
// both (the kick more probable than not, and that velocity over 100 cm/s: v_b's reading, which
// follows the more probable mode).
struct KickReading {
  double kicked_probability = 0.0;
  Eigen::Vector2d velocity_cm_s = Eigen::Vector2d::Zero();
  // The rolling (or resting) hypothesis' mean velocity, where an observer keeps one.
  Eigen::Vector2d rolling_velocity_cm_s = Eigen::Vector2d::Zero();
  bool seen = false;
  // v_b's own reading instead: the posterior mean velocity over both hypotheses (the rest's is
  // 0) over 100 cm/s — stricter, since a kick just past even odds halves the speed.
  bool seen_by_mean_velocity = false;
};

// A Bayesian observer of ball detections in the field frame, each with its noise covariance: the
// ball lay still (where the detections before the kick put it) and is then either still at rest
// or kicked with the filter's velocity prior, N(0, σ² I). kUnknownTime is the fair reference of
// what the filter's model could at best infer: a kick at any frame 1..k from the first frame
// after the rest (prior p (1 − p)^(j−1) each, p = 1 − e^(−rate·dt), as the filter's rate), against
// "not yet" with (1 − p)^k. kKnownTime is told the kick came at frame 1 and weighs it with the
// prior odds of one frame's kick (p against 1 − p): neither an upper bound (a wrong prior for a
// kick known to have come) nor the filter's problem; kept to show how much the kick time's
// prior weighs.
class KickObserver {
 public:
  enum class KickTime { kUnknown, kKnown };
  KickObserver(const FilterParams& fp, double frame_dt_s, KickTime kick_time);
  // A detection at rest, before the kick.
  void at_rest(Vec2 z_cm, const Eigen::Matrix2d& R);
  // A detection `frame` frames from the kick (1: the kick's own frame).
  void after_kick(int frame, Vec2 z_cm, const Eigen::Matrix2d& R);
  // The reading after `frame` frames from the kick, with the detections given so far.
  KickReading reading(int frame) const;

 private:
  struct After {
    int frame;
    Eigen::Vector2d z;
    Eigen::Matrix2d R;
  };
  // The log marginal likelihood of the detections after the kick, up to a constant shared by all
  // hypotheses, for a kick at frame `kick_frame` (0: none); sets *velocity to v's posterior mean.
  double log_evidence(int kick_frame, Eigen::Vector2d* velocity) const;

  double velocity_var_cm2_s2_, frame_dt_s_, p_kick_per_frame_;
  KickTime kick_time_;
  Eigen::Matrix2d rest_info_ = Eigen::Matrix2d::Zero();
  Eigen::Vector2d rest_info_z_ = Eigen::Vector2d::Zero();
  std::vector<After> after_;
};

// The filter's approximations, each of which a KickModelObserver can add to the reference's model
// (all false: the reference, KickObserver kUnknown, computed frame by frame as a Gaussian sum), to
// measure apart what each costs (docs/kick-far-2026-12-24.md, "Session 16: the gap measured
// apart").
struct ModelApproximations {
  // (a) both modes' white-acceleration process noise (ball_accel_sd_cm_s2), and the rolling
  // mode's velocity prior at its start (ball_initial_velocity_sd_cm_s): the reference's rest has
  // velocity exactly 0 and its kicked ball an exactly constant velocity.
  bool process_noise = false;
  // (a) split (each with process_noise false): the white-acceleration noise on one mode only (with
  // the rolling mode's velocity prior), or the rolling mode's velocity prior alone (no
  // acceleration noise), or the acceleration noise alone (the rest's velocity starts at exactly 0).
  bool process_noise_rolling_only = false, process_noise_kicked_only = false;
  bool velocity_prior_only = false, acceleration_noise_only = false;
  // (b) one Gaussian for "kicked at any earlier frame", moment-matched at every kick entry (the
  // IMM merge), instead of one hypothesis per kick frame.
  bool one_kicked_gaussian = false;
  // (c) the filter's ball gate (ball_gate_chi2 on the nearer believed mode) and its re-acquisition
  // after repeated rejections; false-positive ball detections are then given too (the reference
  // is given the real ball's only).
  bool gate = false;
  // (e1) kicks expected in the rest second as well (the filter does not know the ball lay still):
  // the kicked mode lives through the rest.
  bool kicks_during_rest = false;
  // (e) the kicked mode's exit rate back to rolling (ball_kicked_mode_exit_rate_per_s); only with
  // one_kicked_gaussian (one hypothesis per exit would grow without bound).
  bool exit_rate = false;
  // (f) the filter's order: predict both modes, then mix, the newly kicked mode getting the
  // impulse of a kick at a uniform moment within the step; the reference kicks at the step's start.
  bool filter_order = false;
  // (g) predictions deferred to frames with a ball or landmark detection, over the summed time.
  bool deferred_prediction = false;
  // (h) kicks only in frames the filter's kick bound allows them (set_kick_possible).
  bool kick_bound = false;
  // Not one of the filter's approximations but a candidate change to it: a kick replaces the
  // ball's velocity (N(0, σ² I), uncorrelated with the position) instead of adding to the rolling
  // mode's (the filter's kick: rolling + impulse).
  bool kick_resets_velocity = false;
};

// A Gaussian-sum observer of the ball in the field frame (state x, y, vx, vy), frame by frame, with
// the filter's kick prior and the approximations chosen (ModelApproximations). Without any it is
// KickObserver(kUnknown) (one rolling hypothesis at rest and one per kick frame), which checks it.
class KickModelObserver {
 public:
  KickModelObserver(const FilterParams& fp, const WorldParams& wp, ModelApproximations a);
  // One frame: `after` frames from the kick (≤ 0 before it), whether the filter's bound allowed
  // kicks, whether the filter predicted in this frame (a ball or landmark detection), and the ball
  // detections given (field frame, with noise covariance).
  void frame(int after, bool kick_possible, bool predicted, const std::vector<Vec2>& z_cm,
             const std::vector<Eigen::Matrix2d>& R);
  KickReading reading() const;
  // The rolling mode's velocity sd (cm/s, the larger axis of its moment-matched covariance).
  double rolling_velocity_sd_cm_s() const;
  // The log marginal likelihood of the ball detections so far (from the second one), as a
  // particle's ball weight multiplies it up.
  double log_evidence() const { return log_evidence_; }
  // v_b's reading of this observer alone: the more probable mode's mean velocity.
  Eigen::Vector2d more_probable_velocity_cm_s() const;

 private:
  struct Component {
    bool kicked;
    double log_w;
    Eigen::Vector4d m;
    Eigen::Matrix4d P;
  };
  void step(double dt_s, bool kicks);
  void kick_entries(double dt_s, bool kicks);
  void update(Vec2 z_cm, const Eigen::Matrix2d& R);
  void restart_at(Vec2 z_cm, const Eigen::Matrix2d& R, double kicked_share);
  void normalise();

  FilterParams fp_;
  WorldParams wp_;
  ModelApproximations a_;
  std::vector<Component> c_;
  double pending_dt_s_ = 0.0;
  int rejections_ = 0;
  double log_evidence_ = 0.0;
};

// A ball detection in the field frame by `robot` (the true pose, or the filter's estimate), with
// the world's noise covariance for it there (range and bearing noise, WorldParams).
Vec2 detection_in_field(const Pose& robot, const Detection& d, const WorldParams& wp,
                        Eigen::Matrix2d& R);

struct KickTrial {
  bool seen_every_window = true;     // the ball detected in each 0.5 s of the 2 s after the kick
  double mean_error_cm = 0.0;        // estimate vs truth over those 2 s, in the robot's frame
  bool within_at_every_mark = true;  // ... and within two diameters at each 0.5 s mark
  // The first mark that is not (1–4: 0.5–2 s after the kick; 0: none): how far the estimate
  // trails the ball along its path there (negative: behind it) and how far the ball is.
  int first_off_mark = 0;
  double off_along_path_cm = 0.0;
  double off_range_cm = 0.0;
  bool lost = false;        // the episode's blind-look rule fired within 4 s of the kick
  bool speed_seen = false;  // v_b > 100 cm/s within 5 frames of the kick
  int speed_first_frame = 0;  // the first frame from the kick with v_b > 100 cm/s in 2 s (0: none)
  bool speed_over_at_one_decision = false;  // v_b > 100 cm/s at the kick's 15th frame (0.5 s)
  // Of the kick's first 15 frames (one decision's 0.5 s), those with v_b > 100 cm/s: over 15, the
  // chance that the first decision after the kick, at a uniform moment, reads a fast ball.
  int speed_over_frames_in_decision = 0;
  // The same reading within 5 frames by the reference observers of the same detections: kick
  // time unknown with the robot's true pose (the reference), the same with the filter's own pose
  // estimate instead, and kick time known (KickObserver).
  bool unknown_time_seen = false, unknown_time_estimated_pose_seen = false;
  bool known_time_seen = false;
  bool unknown_time_mean_velocity_seen = false;  // the reference read as v_b is (KickReading)
  int detections_in_five_frames = 0;             // of the ball, in the 5 frames from the kick
  bool kick_ruled_out_at_kick = false;  // the kick bound kept the kicked mode out at the kick
  // Frames before the kick that saw the ball and the kicker, and of them those that measured the
  // two over 40 cm apart (they stand 17 cm apart).
  int both_seen_before = 0, read_over_40cm_before = 0;
  // The ball's distance from the robot when the two conditions part (the landmark look begins,
  // 0–0.5 s before the kick; the robot walks at most 12 cm meanwhile).
  double kick_range_cm = 0.0;
  bool hit_our_robot = false;     // the kicked ball met our body within the 2 s
  bool hidden_by_kicker = false;  // the kicker's body hid it in a look within the 2 s
};

// One frame of a trial as the filter and the observers left it, for a caller's own log.
struct KickFrame {
  int after = 0;  // frames from the kick, this one included (≤ 0: before it)
  const World& world;
  const BallPoseFilter& filter;
  const OpponentView& view_before;  // the opponent view the frame's kick bound read
  bool kick_possible = false;
  const FrameObservation& observation;   // all of the frame's detections, as the filter had them
  const Detection* ball = nullptr;       // the real ball's detection, if any
  KickReading unknown_time, known_time;  // after the kick; default before it
};

// One trial (run for 4 s after the kick): the robot starts in its own half facing the target goal
// with the ball 40–180 cm ahead and walks to it as in an episode (it never grabs); after 1 s of
// watching, the opponent, standing with its nose at the ball, kicks it at the world's kick speed
// in a uniformly random direction (one that would put the kicker's body within reach of our
// robot's is drawn again). With `watch`, the head stays on the ball; else the decision that
// contains the kick looks at the target goal (it began 0–0.5 s before the kick), and every later
// one at the ball. `on_frame`, if given, sees every frame.
KickTrial run_kick_trial(std::uint64_t seed, bool watch,
                         const std::function<void(const KickFrame&)>& on_frame = {});

}  // namespace activesense
