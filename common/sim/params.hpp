// WorldParams: every number of the simulated RoboCup world (docs/simulator.md), with
// its unit in its name and the spec's value as its default. for_each_param lists each one with
// its JSON name and valid range, so configuration loading, dumping and validation share one table.
#pragma once

namespace activesense {

struct WorldParams {
  // Field (2003/2004 four-legged league): origin at the centre, x toward the target goal.
  double field_length_cm = 440.0;
  double field_width_cm = 290.0;
  double wall_restitution = 0.5;
  double goal_width_cm = 60.0;
  double goal_depth_cm = 30.0;
  double marker_height_cm = 40.0;
  double marker_band_low_cm = 20.0;
  double marker_band_high_cm = 40.0;
  double goal_height_cm = 30.0;
  double ball_radius_cm = 4.2;
  double ball_deceleration_cm_s2 = 20.0;

  // Robot body, in the robot frame (x ahead of the pose centre, y to the left).
  double body_length_cm = 30.0;
  double body_width_cm = 18.0;
  double grab_window_ahead_cm = 14.0;
  double grab_window_size_cm = 6.0;
  double leg_size_cm = 5.0;
  double leg_ahead_cm = 12.0;
  double leg_lateral_cm = 7.0;

  // Walking.
  double max_forward_cm_s = 25.0;
  double max_sideways_cm_s = 12.0;
  double max_turn_rad_s = 1.5707963267948966;  // 90 deg/s
  double max_linear_accel_cm_s2 = 60.0;
  double max_turn_accel_rad_s2 = 6.0;
  // Odometry error, as standard deviations of a random walk: sigma^2 grows linearly with the
  // distance walked (per metre) or the angle turned (per radian).
  double odometry_along_sd_cm_per_m = 8.0;
  double odometry_across_sd_cm_per_m = 5.0;
  double odometry_heading_sd_rad_per_m = 0.06981317007977318;  // 4 deg
  double odometry_turn_sd_per_rad = 0.05;
  // Episode-constant bias (worn legs), drawn once per episode.
  double bias_heading_drift_sd_rad_per_m = 0.05235987755982988;  // 3 deg
  double bias_translation_scale_sd = 0.05;
  double bias_turn_scale_sd = 0.05;

  // Head and camera.
  double camera_hfov_rad = 0.9930923;  // 56.9 deg
  double camera_vfov_rad = 0.7888888;  // 45.2 deg
  double pan_limit_rad = 1.5358897;    // 88 deg
  double max_pan_speed_rad_s = 4.0;
  double motion_blur_pan_speed_rad_s = 1.5;
  double camera_height_cm = 20.0;
  double landmarks_hidden_when_tracking_ball_within_cm = 200.0;

  // Detection.
  double landmark_detection_probability = 0.95;
  double ball_detection_probability_at_0m = 0.95;
  double ball_detection_probability_loss_per_m = 0.15;
  double ball_detection_probability_min = 0.2;
  double false_positive_probability = 0.01;
  double opponent_detection_probability = 0.9;
  // Measurement noise: ball range sd = sqrt(a + b * d_cm) cm.
  double ball_range_variance_cm2 = 25.0;
  double ball_range_variance_per_cm = 0.8;
  double ball_bearing_sd_rad = 0.08726646;  // 5 deg
  double marker_range_sd_cm = 25.0;
  double marker_bearing_sd_rad = 0.09599311;  // 5.5 deg
  double goal_range_sd_cm = 30.0;
  double goal_bearing_sd_rad = 0.17453293;  // 10 deg
  double min_range_cm = 5.0;
  double max_range_cm = 600.0;

  // Kicks.
  double straight_kick_speed_cm_s = 180.0;
  double head_kick_speed_cm_s = 140.0;
  double kick_speed_relative_sd = 0.1;
  double kick_direction_sd_rad = 0.06981317;  // 4 deg
  double kick_failure_probability = 0.05;

  // Opponent robot.
  double opponent_speed_cm_s = 20.0;
  double opponent_kick_speed_cm_s = 180.0;
  double opponent_reach_cm = 6.0;
  // The disc of a robot's body: it hides what lies behind the opponent, stops the ball at the
  // opponent, and the two robots (same body) keep their centres at least two radii apart.
  double opponent_body_radius_cm = 12.0;
  double opponent_height_cm = 25.0;  // the camera sees it between the floor and this height

  // Contacts and grabs. A ball pushed by the body leaves with the body's velocity times this.
  double body_push_speed_ratio = 1.1;
  // A grab that closes on nothing nudges a ball lying ahead of the chin: up to this far beyond
  // the grab window's centre, within this far to either side, at this speed.
  double grab_miss_nudge_reach_cm = 10.0;
  double grab_miss_nudge_half_width_cm = 10.0;
  double grab_miss_nudge_speed_cm_s = 20.0;

  // False positives are reported at a range drawn uniformly from min_range_cm to this.
  double false_positive_max_range_cm = 400.0;

  // Time.
  double frame_rate_hz = 30.0;

  // Episode start.
  double start_min_wall_distance_cm = 30.0;
  double ball_start_min_robot_distance_cm = 50.0;
  double ball_start_min_wall_distance_cm = 20.0;

  double frame_dt_s() const { return 1.0 / frame_rate_hz; }
  double half_length_cm() const { return field_length_cm / 2.0; }
  double half_width_cm() const { return field_width_cm / 2.0; }
  double robots_contact_distance_cm() const { return 2.0 * opponent_body_radius_cm; }
  // How far apart the opponent starts from our robot: a body length, and never in contact.
  double opponent_start_min_robot_distance_cm() const {
    return body_length_cm > robots_contact_distance_cm() ? body_length_cm
                                                         : robots_contact_distance_cm();
  }
};

// Calls f(name, member, min, max) for every parameter.
template <class P, class F>
void for_each_param(P& p, F&& f) {
  f("field_length_cm", p.field_length_cm, 100.0, 2000.0);
  f("field_width_cm", p.field_width_cm, 100.0, 2000.0);
  f("wall_restitution", p.wall_restitution, 0.0, 1.0);
  f("goal_width_cm", p.goal_width_cm, 10.0, 500.0);
  f("goal_depth_cm", p.goal_depth_cm, 1.0, 200.0);
  f("marker_height_cm", p.marker_height_cm, 1.0, 200.0);
  f("marker_band_low_cm", p.marker_band_low_cm, 0.0, 200.0);
  f("marker_band_high_cm", p.marker_band_high_cm, 0.0, 200.0);
  f("goal_height_cm", p.goal_height_cm, 1.0, 200.0);
  f("ball_radius_cm", p.ball_radius_cm, 0.5, 50.0);
  f("ball_deceleration_cm_s2", p.ball_deceleration_cm_s2, 0.0, 1000.0);
  f("body_length_cm", p.body_length_cm, 1.0, 200.0);
  f("body_width_cm", p.body_width_cm, 1.0, 200.0);
  f("grab_window_ahead_cm", p.grab_window_ahead_cm, 0.0, 100.0);
  f("grab_window_size_cm", p.grab_window_size_cm, 0.5, 50.0);
  f("leg_size_cm", p.leg_size_cm, 0.0, 50.0);
  f("leg_ahead_cm", p.leg_ahead_cm, -100.0, 100.0);
  f("leg_lateral_cm", p.leg_lateral_cm, 0.0, 100.0);
  f("max_forward_cm_s", p.max_forward_cm_s, 1.0, 500.0);
  f("max_sideways_cm_s", p.max_sideways_cm_s, 0.0, 500.0);
  f("max_turn_rad_s", p.max_turn_rad_s, 0.1, 20.0);
  f("max_linear_accel_cm_s2", p.max_linear_accel_cm_s2, 1.0, 10000.0);
  f("max_turn_accel_rad_s2", p.max_turn_accel_rad_s2, 0.1, 1000.0);
  f("odometry_along_sd_cm_per_m", p.odometry_along_sd_cm_per_m, 0.0, 100.0);
  f("odometry_across_sd_cm_per_m", p.odometry_across_sd_cm_per_m, 0.0, 100.0);
  f("odometry_heading_sd_rad_per_m", p.odometry_heading_sd_rad_per_m, 0.0, 3.0);
  f("odometry_turn_sd_per_rad", p.odometry_turn_sd_per_rad, 0.0, 3.0);
  f("bias_heading_drift_sd_rad_per_m", p.bias_heading_drift_sd_rad_per_m, 0.0, 3.0);
  f("bias_translation_scale_sd", p.bias_translation_scale_sd, 0.0, 1.0);
  f("bias_turn_scale_sd", p.bias_turn_scale_sd, 0.0, 1.0);
  f("camera_hfov_rad", p.camera_hfov_rad, 0.01, 3.1);
  f("camera_vfov_rad", p.camera_vfov_rad, 0.01, 3.1);
  f("pan_limit_rad", p.pan_limit_rad, 0.0, 3.14);
  f("max_pan_speed_rad_s", p.max_pan_speed_rad_s, 0.01, 100.0);
  f("motion_blur_pan_speed_rad_s", p.motion_blur_pan_speed_rad_s, 0.0, 100.0);
  f("camera_height_cm", p.camera_height_cm, 0.0, 200.0);
  f("landmarks_hidden_when_tracking_ball_within_cm",
    p.landmarks_hidden_when_tracking_ball_within_cm, 0.0, 10000.0);
  f("landmark_detection_probability", p.landmark_detection_probability, 0.0, 1.0);
  f("ball_detection_probability_at_0m", p.ball_detection_probability_at_0m, 0.0, 1.0);
  f("ball_detection_probability_loss_per_m", p.ball_detection_probability_loss_per_m, 0.0, 1.0);
  f("ball_detection_probability_min", p.ball_detection_probability_min, 0.0, 1.0);
  f("false_positive_probability", p.false_positive_probability, 0.0, 1.0);
  f("opponent_detection_probability", p.opponent_detection_probability, 0.0, 1.0);
  f("ball_range_variance_cm2", p.ball_range_variance_cm2, 0.0, 1e6);
  f("ball_range_variance_per_cm", p.ball_range_variance_per_cm, 0.0, 1e4);
  f("ball_bearing_sd_rad", p.ball_bearing_sd_rad, 0.0, 3.0);
  f("marker_range_sd_cm", p.marker_range_sd_cm, 0.0, 1000.0);
  f("marker_bearing_sd_rad", p.marker_bearing_sd_rad, 0.0, 3.0);
  f("goal_range_sd_cm", p.goal_range_sd_cm, 0.0, 1000.0);
  f("goal_bearing_sd_rad", p.goal_bearing_sd_rad, 0.0, 3.0);
  f("min_range_cm", p.min_range_cm, 0.0, 1000.0);
  f("max_range_cm", p.max_range_cm, 1.0, 10000.0);
  f("straight_kick_speed_cm_s", p.straight_kick_speed_cm_s, 1.0, 10000.0);
  f("head_kick_speed_cm_s", p.head_kick_speed_cm_s, 1.0, 10000.0);
  f("kick_speed_relative_sd", p.kick_speed_relative_sd, 0.0, 1.0);
  f("kick_direction_sd_rad", p.kick_direction_sd_rad, 0.0, 3.0);
  f("kick_failure_probability", p.kick_failure_probability, 0.0, 1.0);
  f("opponent_speed_cm_s", p.opponent_speed_cm_s, 0.0, 1000.0);
  f("opponent_kick_speed_cm_s", p.opponent_kick_speed_cm_s, 0.0, 10000.0);
  f("opponent_reach_cm", p.opponent_reach_cm, 0.0, 100.0);
  f("opponent_body_radius_cm", p.opponent_body_radius_cm, 0.0, 200.0);
  f("opponent_height_cm", p.opponent_height_cm, 0.0, 200.0);
  f("body_push_speed_ratio", p.body_push_speed_ratio, 0.0, 10.0);
  f("grab_miss_nudge_reach_cm", p.grab_miss_nudge_reach_cm, 0.0, 100.0);
  f("grab_miss_nudge_half_width_cm", p.grab_miss_nudge_half_width_cm, 0.0, 100.0);
  f("grab_miss_nudge_speed_cm_s", p.grab_miss_nudge_speed_cm_s, 0.0, 1000.0);
  f("false_positive_max_range_cm", p.false_positive_max_range_cm, 0.0, 10000.0);
  f("frame_rate_hz", p.frame_rate_hz, 1.0, 1000.0);
  f("start_min_wall_distance_cm", p.start_min_wall_distance_cm, 0.0, 500.0);
  f("ball_start_min_robot_distance_cm", p.ball_start_min_robot_distance_cm, 0.0, 500.0);
  f("ball_start_min_wall_distance_cm", p.ball_start_min_wall_distance_cm, 0.0, 500.0);
}

}  // namespace activesense
