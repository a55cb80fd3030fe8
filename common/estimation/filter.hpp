// The state estimator: a Rao-Blackwellised particle filter. Particles over the robot pose (kept in
// contiguous arrays), each with a multi-model Kalman filter over the ball (x, y, vx, vy in field
// coordinates). Without an opponent (or with ball_kick_rate_per_s 0) only the "rolling" mode runs
// (deceleration as in the world, wall bounces; a ball at rest is its zero-speed case). With one, an
// interacting multiple model of three ball-motion modes per particle, with their probabilities: "at
// rest" (velocity exactly 0, no process noise: a ball lying still gets no apparent velocity from
// its detections' noise, which hid a kick's first steps), "rolling", and "kicked" (entered from
// rest or rolling with a wide velocity prior at the kick rate); rest is left by a push to rolling,
// rolling comes to rest, a kicked ball is taken for a rolling one again (ModeTransitions). All
// modes compete on every ball detection, so a kick is taken up within a few frames of being seen.
// "Grabbed" is the held state the world announces. It reads only odometry and detections (never the
// world's truth), and hands the controllers the mean estimates and the augmented state's entropies
// H_r, H_b, H_θg in nats. Motion updates are deferred: odometry is accumulated and applied to the
// particles only when a detection, a decision or an event needs them (the mean estimate composes
// the pending motion), which keeps frames without detections cheap. Not thread-safe; one filter per
// episode.
#pragma once

#include <Eigen/Dense>
#include <algorithm>
#include <cstdint>
#include <vector>

#include "estimation/ball_modes.hpp"
#include "estimation/filter_params.hpp"
#include "geometry/geometry.hpp"
#include "random/rng.hpp"
#include "sim/params.hpp"
#include "sim/world.hpp"

namespace activesense {

struct Entropies {
  double robot = 0.0;         // H_r
  double ball = 0.0;          // H_b
  double goal_bearing = 0.0;  // H_θg
};

struct Estimate {
  Pose pose;                      // weighted mean robot pose
  Vec2 ball_cm;                   // mean ball, field coordinates
  Vec2 ball_velocity_cm_s;        // mean ball velocity, field coordinates
  Vec2 ball_relative_cm;          // mean ball in the robot frame of the mean pose
  double goal_bearing_rad = 0.0;  // bearing of the target goal centre from the mean pose
  bool ball_held = false;
};

// One mode's ball detection innovations over particles: the filter's scratch between its gate
// and its correction, one array per quantity (particle i at [i]), all in one allocation.
class BallInnovations {
 public:
  void resize(int n) {
    n_ = n;
    storage_.resize(9 * static_cast<std::size_t>(n));
  }
  double* v0() { return array(0); }  // z - H m
  double* v1() { return array(1); }
  double* s00() { return array(2); }  // S = H P Hᵀ + R
  double* s01() { return array(3); }
  double* s10() { return array(4); }
  double* s11() { return array(5); }
  double* det() { return array(6); }  // det S
  double* d2() { return array(7); }   // squared Mahalanobis distance
  double* lik() { return array(8); }  // Gaussian density up to the 2π shared by all
  lanes::InnovationLanes lanes() { return {v0(), v1(), s00(), s01(), s10(), s11(), det(), d2()}; }

 private:
  double* array(int q) { return storage_.data() + static_cast<std::size_t>(q) * n_; }
  int n_ = 0;
  std::vector<double> storage_;
};

class BallPoseFilter {
 public:
  // With `opponent_plays` the ball may be kicked by someone else at params.ball_kick_rate_per_s;
  // without, nothing but our robot moves it (and its kick ends the episode), and the filter runs
  // the rolling mode only.
  BallPoseFilter(const WorldParams& world, const FilterParams& params, const FieldGeometry& field,
                 bool opponent_plays = false);

  // The initial belief: pose particles around `belief_centre`, the ball from one detection.
  void reset(const Pose& belief_centre, const Detection* first_ball, Rng& rng);
  // One frame: defers the odometry, then applies every detection.
  void update(const FrameObservation& obs, Rng& rng);
  void on_grabbed(Rng& rng);
  void on_released();
  // The grab closed on nothing: the ball is not where the estimate put it. Widens the ball's
  // position uncertainty so that the next detection is accepted wherever it is.
  void on_grab_missed();
  // Whether someone may kick the ball now (the opponent may be at it); the kicked mode is entered
  // at the kick rate only meanwhile. True until told otherwise.
  void set_kick_possible(bool possible) { kick_possible_ = possible; }

  Estimate estimate() const;
  Entropies entropies(Rng& rng);

  // Whether the ball's algebra runs four particles at a time (AVX: by default where the build has
  // it and the CPU too) or two (SSE2); both give the same bits, which a test checks with this.
  void set_avx_lanes(bool wanted);
  bool avx_lanes() const { return avx_lanes_; }

  int particle_count() const { return static_cast<int>(x_.size()); }
  // Per-particle access for tests and traces (after flush).
  void flush(Rng& rng);
  Pose particle_pose(int i) const { return {x_[i], y_[i], th_[i]}; }
  double particle_weight(int i) const { return w_[i]; }
  // Particle i's ball: the moment-matched Gaussian over its modes, and the kicked mode's share.
  Eigen::Vector4d ball_mean(int i) const;
  Eigen::Matrix4d ball_cov(int i) const;
  double kicked_probability(int i) const { return kicking() ? kick_prob_[i] : 0.0; }
  double at_rest_probability(int i) const { return kicking() ? rest_prob_[i] : 0.0; }
  // The kicked mode's own mean (with the kicked mode; the rolling mode's without).
  Eigen::Vector4d kicked_mode_mean(int i) const {
    return kicking() ? kick_.mean_of(i) : ball_.mean_of(i);
  }

 private:
  void apply_motion(Rng& rng);
  void ball_update(const Detection& d);
  void landmark_update(const Detection& d);
  void normalise_and_maybe_resample(Rng& rng);
  // kicked_share, rest_share: the kicked and at-rest modes' probabilities afterwards (with the
  // kicked mode).
  void reset_ball_from(const Detection& d, double kicked_share, double rest_share);
  void refresh_mean();
  void set_heading(int i, double theta_rad);
  // The IMM step's transition probabilities over dt_s (mix_modes in filter.cpp).
  lanes::ModeTransitions mode_transitions(double dt_s) const;
  bool kicking() const { return kicking_; }
  // The rolling mode's share of particle i (with the kicked mode): what the other two leave.
  double rolling_share(int i) const { return std::max(0.0, (1.0 - rest_prob_[i]) - kick_prob_[i]); }

  const WorldParams& world_;
  FilterParams params_;
  FieldGeometry field_;
  bool kicking_ = false;
  bool avx_lanes_ = false;
  bool kick_possible_ = true;
  // Faster than our robot can move a ball: the opponent's kick (the world's rule).
  double our_fastest_push_cm_s_ = 0.0;
  std::vector<double> x_, y_, th_, w_;
  std::vector<double> cos_th_, sin_th_;  // cached cos/sin of th_, kept in step with it
  BallModeArrays ball_;                  // the rolling mode's Kalman filter per particle
  // The kicked and at-rest modes per particle (only with a kick rate): their Kalman filters and
  // probabilities (the at-rest mode's velocity and its covariance are exactly 0).
  BallModeArrays kick_, rest_;
  std::vector<double> kick_prob_, rest_prob_;
  // Deferred motion since the last flush.
  Pose pending_;
  double pending_dist_cm_ = 0.0;
  double pending_turn_rad_ = 0.0;
  double pending_dt_s_ = 0.0;
  bool ball_held_ = false;
  int ball_rejections_ = 0;
  // Mean at the last flush; estimate() composes the pending motion onto it.
  Pose mean_pose_;
  Vec2 mean_ball_, mean_ball_velocity_;
  // The probability, over particles and modes, that the ball rolls faster than our fastest push.
  double fast_ball_share_ = 0.0;
  // Scratch buffers reused across resamplings and entropy computations.
  std::vector<double> scratch_w_;
  std::vector<double> scratch_modes_;
  std::vector<std::uint64_t> scratch_keys_;
  std::vector<int> scratch_idx_;
  BallInnovations innov_, kick_innov_, rest_innov_;  // the rolling, kicked and at-rest modes'.
};

}  // namespace activesense
