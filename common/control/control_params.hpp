// ControlParams: the fixed controllers' settings with their defaults, and for_each_control_param's
// table of JSON names and ranges. Header-only, so the configuration room holds them without linking
// the controllers.
#pragma once

namespace activesense {

struct ControlParams {
  double dock_fix_within_cm = 60.0;
  double dock_release_beyond_cm = 100.0;
  double slow_zone_cm = 30.0;
  double slow_speed_cm_s = 8.0;
  double max_lateral_offset_for_forward_cm = 4.0;
  double grab_tolerance_cm = 1.5;
  int grab_settle_frames = 10;
  double kick_aim_tolerance_rad = 0.08726646;  // 5 deg
  double max_hold_s = 3.0;                     // the league's ball-holding limit
  double turn_cost_cm_per_rad = 30.0;
  double approach_standoff_cm = 20.0;
  double ball_clearance_cm = 25.0;
  double position_gain_per_s = 1.5;
  double heading_gain_per_s = 2.5;
  // Beyond this heading error the turn direction, once chosen, is kept: with the target nearly
  // behind, the sign of the error flips with every small estimate change and the robot dithered
  // in place until it lost the ball (seen in traces).
  double turn_commit_beyond_rad = 2.5;
  // After a grab that closed on nothing the robot steps back for this long: the ball estimate
  // was wrong, and from the grab distance a camera tilted at the believed ball sees too little
  // floor to find it (traces showed robots waiting at an empty spot until the ball was lost).
  double back_off_after_grab_miss_s = 1.0;
  // The numbers from here on were literals in controllers.cpp, some written as multiples of
  // another parameter (2 x slow_speed_cm_s, position_gain_per_s x 2, approach_standoff_cm / 2);
  // each now stands alone with the value those gave, so the defaults act bit for bit as before.
  double back_off_speed_cm_s = 16.0;
  // Final approach (within slow_zone_cm): the gain that centres the ball, the turn-rate cap, and
  // the backward creep when the ball is off to the side and within this distance of the grab
  // window's depth (back off rather than sweep a leg into it).
  double final_approach_gain_per_s = 3.0;
  double final_approach_max_turn_rad_s = 0.5;
  double sidestep_back_off_within_cm = 2.0;
  double sidestep_back_off_speed_cm_s = 4.0;
  // Far approach: the robot counts as behind the docking spot beyond this distance behind it;
  // detours pass the ball this far outside ball_clearance_cm; the speed toward a waypoint is
  // position_gain_per_s x distance + min_approach_speed_cm_s; beyond face_travel_beyond_cm the
  // robot faces where it walks; a heading error beyond slow_turn_beyond_rad cuts the forward
  // speed to turning_speed_fraction.
  double behind_spot_beyond_cm = 10.0;
  double detour_margin_cm = 15.0;
  double min_approach_speed_cm_s = 5.0;
  double face_travel_beyond_cm = 40.0;
  double slow_turn_beyond_rad = 1.0;
  double turning_speed_fraction = 0.3;
};

template <class P, class F>
void for_each_control_param(P& p, F&& f) {
  f("dock_fix_within_cm", p.dock_fix_within_cm, 0.0, 1000.0);
  f("dock_release_beyond_cm", p.dock_release_beyond_cm, 0.0, 10000.0);
  f("slow_zone_cm", p.slow_zone_cm, 0.0, 1000.0);
  f("slow_speed_cm_s", p.slow_speed_cm_s, 0.1, 500.0);
  f("max_lateral_offset_for_forward_cm", p.max_lateral_offset_for_forward_cm, 0.0, 100.0);
  f("grab_tolerance_cm", p.grab_tolerance_cm, 0.0, 100.0);
  f("grab_settle_frames", p.grab_settle_frames, 1, 1000);
  f("kick_aim_tolerance_rad", p.kick_aim_tolerance_rad, 0.0, 3.2);
  f("max_hold_s", p.max_hold_s, 0.0, 100.0);
  f("turn_cost_cm_per_rad", p.turn_cost_cm_per_rad, 0.0, 1000.0);
  f("approach_standoff_cm", p.approach_standoff_cm, 0.0, 500.0);
  f("ball_clearance_cm", p.ball_clearance_cm, 0.0, 500.0);
  f("position_gain_per_s", p.position_gain_per_s, 0.0, 100.0);
  f("heading_gain_per_s", p.heading_gain_per_s, 0.0, 100.0);
  f("turn_commit_beyond_rad", p.turn_commit_beyond_rad, 0.0, 3.1416);
  f("back_off_after_grab_miss_s", p.back_off_after_grab_miss_s, 0.0, 10.0);
  f("back_off_speed_cm_s", p.back_off_speed_cm_s, 0.0, 500.0);
  f("final_approach_gain_per_s", p.final_approach_gain_per_s, 0.0, 100.0);
  f("final_approach_max_turn_rad_s", p.final_approach_max_turn_rad_s, 0.0, 20.0);
  f("sidestep_back_off_within_cm", p.sidestep_back_off_within_cm, -100.0, 100.0);
  f("sidestep_back_off_speed_cm_s", p.sidestep_back_off_speed_cm_s, 0.0, 500.0);
  f("behind_spot_beyond_cm", p.behind_spot_beyond_cm, 0.0, 500.0);
  f("detour_margin_cm", p.detour_margin_cm, 0.0, 500.0);
  f("min_approach_speed_cm_s", p.min_approach_speed_cm_s, 0.0, 500.0);
  f("face_travel_beyond_cm", p.face_travel_beyond_cm, 0.0, 1000.0);
  f("slow_turn_beyond_rad", p.slow_turn_beyond_rad, 0.0, 3.1416);
  f("turning_speed_fraction", p.turning_speed_fraction, 0.0, 1.0);
}

}  // namespace activesense
