// FilterParams: the particle filter's settings with their defaults, and for_each_filter_param's
// table of JSON names and ranges. Header-only and free of Eigen, so the configuration room (and
// through it the REST API) holds them without linking the filter.
#pragma once

namespace activesense {

struct FilterParams {
  int particle_count = 200;
  // The filter's odometry noise, as a multiple of the world's (it does not know the bias).
  double motion_noise_scale = 1.5;
  double resample_ess_fraction = 0.5;
  double random_particle_fraction = 0.02;
  double random_particle_sd_cm = 40.0;
  double random_particle_sd_rad = 0.4363323;  // 25 deg
  double initial_belief_sd_cm = 30.0;
  double initial_belief_sd_rad = 0.34906585;  // 20 deg
  double ball_accel_sd_cm_s2 = 40.0;
  double ball_initial_velocity_sd_cm_s = 20.0;
  double ball_gate_chi2 = 13.8;  // 99.9 % of a 2-dof chi-square
  int ball_reacquire_after_rejections = 3;
  double ball_grab_missed_sd_cm = 20.0;
  double landmark_outlier_probability = 0.05;
  double pose_entropy_cell_cm = 20.0;
  double pose_entropy_cell_rad = 0.34906585;         // 20 deg
  double goal_bearing_entropy_bin_rad = 0.08726646;  // 5 deg
  // Ball belief without a first detection (somewhere on the field, maybe moving), and of a held
  // ball (at the grab point, give or take).
  double ball_unknown_position_sd_cm = 100.0;
  double ball_unknown_velocity_sd_cm_s = 20.0;
  double ball_held_sd_cm = 1.0;
  // The kicked ball-motion mode (see filter.hpp), run when an opponent plays: how often it kicks
  // the ball (rate of a Poisson process; 0 turns the mode off), the kick's velocity prior, and
  // how fast a kicked ball is taken for an ordinary rolling one again.
  double ball_kick_rate_per_s = 1.0;
  double ball_kick_velocity_sd_cm_s = 150.0;
  double ball_kicked_mode_exit_rate_per_s = 0.2;
  // The at-rest mode, run with the kicked one: how often a ball lying still is taken to be set
  // rolling (by our robot's push; it gets ball_initial_velocity_sd_cm_s as its velocity prior),
  // and how often a rolling ball to have come to rest.
  double ball_rest_push_rate_per_s = 0.5;
  double ball_rolling_stop_rate_per_s = 0.5;
  // The opponent kicks only at the ball: kicks are expected only while it may be this close to it
  // (centres: the world's opponent kicks once its nose, 14 cm ahead of its centre, is within 6 cm
  // of the ball's, plus the 0.7 cm it walks in a frame). The detections' noise is in the bound it
  // is compared with (estimation/opponent_view), not here. See set_kick_possible. Kept a number
  // of the filter's, not derived from WorldParams: a robot's filter knows no simulator's world;
  // validate_config (common/config) refuses an opponent world that reaches farther, and
  // tests/estimation/opponent_view_test.cpp fails if the defaults drift apart.
  double ball_kick_possible_within_cm = 21.0;
};

template <class P, class F>
void for_each_filter_param(P& p, F&& f) {
  f("particle_count", p.particle_count, 1, 100000);
  f("motion_noise_scale", p.motion_noise_scale, 0.0, 100.0);
  f("resample_ess_fraction", p.resample_ess_fraction, 0.0, 1.0);
  f("random_particle_fraction", p.random_particle_fraction, 0.0, 1.0);
  f("random_particle_sd_cm", p.random_particle_sd_cm, 0.0, 1000.0);
  f("random_particle_sd_rad", p.random_particle_sd_rad, 0.0, 6.3);
  f("initial_belief_sd_cm", p.initial_belief_sd_cm, 0.0, 1000.0);
  f("initial_belief_sd_rad", p.initial_belief_sd_rad, 0.0, 6.3);
  f("ball_accel_sd_cm_s2", p.ball_accel_sd_cm_s2, 0.0, 10000.0);
  f("ball_initial_velocity_sd_cm_s", p.ball_initial_velocity_sd_cm_s, 0.0, 10000.0);
  f("ball_gate_chi2", p.ball_gate_chi2, 0.1, 1e6);
  f("ball_reacquire_after_rejections", p.ball_reacquire_after_rejections, 1, 1000);
  f("ball_grab_missed_sd_cm", p.ball_grab_missed_sd_cm, 0.0, 1000.0);
  f("landmark_outlier_probability", p.landmark_outlier_probability, 0.0, 1.0);
  f("pose_entropy_cell_cm", p.pose_entropy_cell_cm, 0.1, 1000.0);
  f("pose_entropy_cell_rad", p.pose_entropy_cell_rad, 0.001, 6.3);
  f("goal_bearing_entropy_bin_rad", p.goal_bearing_entropy_bin_rad, 0.001, 6.3);
  f("ball_unknown_position_sd_cm", p.ball_unknown_position_sd_cm, 0.0, 10000.0);
  f("ball_unknown_velocity_sd_cm_s", p.ball_unknown_velocity_sd_cm_s, 0.0, 10000.0);
  f("ball_held_sd_cm", p.ball_held_sd_cm, 0.0, 1000.0);
  f("ball_kick_rate_per_s", p.ball_kick_rate_per_s, 0.0, 1000.0);
  // Neither may be 0: a kicked mode without a velocity prior is the rolling one again, and one
  // never left would absorb every particle's ball (use ball_kick_rate_per_s 0 to turn it off).
  f("ball_kick_velocity_sd_cm_s", p.ball_kick_velocity_sd_cm_s, 1.0, 10000.0);
  f("ball_kicked_mode_exit_rate_per_s", p.ball_kicked_mode_exit_rate_per_s, 0.001, 1000.0);
  // A push rate near 0 would make the at-rest mode a trap (a ball that stopped there could leave it
  // only by a kick): at 0.001 /s a ball pushed at 30 cm/s was never read as moving in 7 of 20
  // seeds, at 0.01 in 2, at 0.05 in none (tests/estimation/filter_test.cpp, BallModes). A stop
  // rate of 0 leaves the mode to the balls first seen at rest.
  f("ball_rest_push_rate_per_s", p.ball_rest_push_rate_per_s, 0.05, 1000.0);
  f("ball_rolling_stop_rate_per_s", p.ball_rolling_stop_rate_per_s, 0.0, 1000.0);
  f("ball_kick_possible_within_cm", p.ball_kick_possible_within_cm, 0.0, 10000.0);
}

}  // namespace activesense
