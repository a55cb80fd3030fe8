// The head and motion controllers; see controllers.hpp.
#include "control/controllers.hpp"

#include <algorithm>
#include <cmath>

namespace activesense {
namespace {

double kick_offset_rad(KickType k) {
  switch (k) {
    case KickType::kStraight:
      return 0.0;
    case KickType::kLeft:
      return kPi / 2;  // a left head kick sends the ball 90° to the left
    case KickType::kRight:
      return -kPi / 2;
  }
  return 0.0;
}

}  // namespace

Vec2 object_position(SensingAction a, const Estimate& e, const FieldGeometry& field) {
  if (a == SensingAction::kLookAtBall) return e.ball_cm;
  return field.landmark_cm[index_of(a) - 1];
}

std::array<double, kSensingActionCount> target_pans(const Estimate& e, const FieldGeometry& field,
                                                    const WorldParams& world) {
  std::array<double, kSensingActionCount> pans{};
  for (int a = 0; a < kSensingActionCount; ++a) {
    const Vec2 rel = to_robot_frame(e.pose, object_position(action_at(a), e, field));
    pans[a] = std::clamp(rel.angle(), -world.pan_limit_rad, world.pan_limit_rad);
  }
  return pans;
}

HeadCommand head_command(SensingAction a, const Estimate& e, const FieldGeometry& field,
                         const WorldParams& world) {
  HeadCommand h;
  // The ball is aimed at where it will be when the next frame is taken (a kicked ball moves 6 cm
  // a frame); markers and goals stand still.
  const Vec2 at = a == SensingAction::kLookAtBall
                      ? e.ball_cm + e.ball_velocity_cm_s * world.frame_dt_s()
                      : object_position(a, e, field);
  const Vec2 rel = to_robot_frame(e.pose, at);
  h.pan_rad = std::clamp(rel.angle(), -world.pan_limit_rad, world.pan_limit_rad);
  if (a == SensingAction::kLookAtBall) {
    // Tilt down to centre the ball; markers and goals are looked at with a level camera.
    h.tilt_rad = -std::atan2(world.camera_height_cm, std::max(rel.norm(), 1.0));
    h.tracks_ball = true;
  }
  return h;
}

HeadCommand pace_head(HeadCommand aim, double current_pan_rad, const WorldParams& world) {
  // A frame taken while the head turns faster than the blur limit sees nothing. While a tracked
  // ball is well inside the view, turning at just under that limit keeps every frame; farther out
  // the head turns at full speed to bring it in (and those frames are blurred).
  const double dt = world.frame_dt_s();
  const double step = kHeadPaceFractionOfBlurLimit * world.motion_blur_pan_speed_rad_s * dt;
  const double off = aim.pan_rad - current_pan_rad;
  if (aim.tracks_ball && std::abs(off) <= kHeadPaceWithinHalfView * world.camera_hfov_rad / 2.0)
    aim.pan_rad = current_pan_rad + std::clamp(off, -step, step);
  return aim;
}

MotionController::MotionController(const WorldParams& world, const ControlParams& params,
                                   const FieldGeometry& field)
    : world_(world), p_(params), field_(field) {}

void MotionController::reset() {
  dock_fixed_ = false;
  dock_ = KickType::kStraight;
  settled_frames_ = 0;
  holding_ = false;
  hold_frames_ = 0;
  turn_sign_ = 0;
  detour_side_ = 0;
  back_off_frames_ = 0;
}

void MotionController::on_event(FrameEvent event) {
  if (event == FrameEvent::kGrabbed) {
    holding_ = true;
    hold_frames_ = 0;
  } else if (event == FrameEvent::kGrabMissed) {
    settled_frames_ = 0;
    back_off_frames_ =
        static_cast<int>(std::lround(p_.back_off_after_grab_miss_s / world_.frame_dt_s()));
  } else if (event == FrameEvent::kKicked || event == FrameEvent::kKickFailed) {
    holding_ = false;
  }
}

void MotionController::command(const Estimate& e, Commands& out) {
  out.walk_velocity = {};
  out.request = MotionRequest::kNone;
  const double dt = world_.frame_dt_s();

  if (holding_) {
    // Turn in place with the ball until the estimated goal lies in the direction of the kick that
    // needs the least turning; kick when aimed or when the holding time is up.
    ++hold_frames_;
    KickType best = KickType::kStraight;
    double best_err = 1e9;
    for (KickType k : {KickType::kStraight, KickType::kLeft, KickType::kRight}) {
      const double err = std::abs(wrap_angle(e.goal_bearing_rad - kick_offset_rad(k)));
      if (err < best_err) best_err = err, best = k;
    }
    const double err = wrap_angle(e.goal_bearing_rad - kick_offset_rad(best));
    if (std::abs(err) < p_.kick_aim_tolerance_rad || hold_frames_ * dt >= p_.max_hold_s) {
      out.request = best == KickType::kStraight ? MotionRequest::kKickStraight
                    : best == KickType::kLeft   ? MotionRequest::kKickLeft
                                                : MotionRequest::kKickRight;
      return;
    }
    out.walk_velocity.theta_rad =
        std::clamp(p_.heading_gain_per_s * err, -world_.max_turn_rad_s, world_.max_turn_rad_s);
    return;
  }

  if (back_off_frames_ > 0) {
    --back_off_frames_;
    out.walk_velocity.x_cm = -p_.back_off_speed_cm_s;
    settled_frames_ = 0;
    return;
  }

  const Vec2 ball = e.ball_cm;
  const Vec2 robot = e.pose.position();
  const double ball_distance = e.ball_relative_cm.norm();
  const double goal_dir = (field_.target_goal_centre_cm() - ball).angle();
  const auto dock_heading = [&](KickType k) { return wrap_angle(goal_dir - kick_offset_rad(k)); };
  const auto dock_spot = [&](KickType k) {
    return ball - unit(dock_heading(k)) * world_.grab_window_ahead_cm;
  };

  if (ball_distance > p_.dock_release_beyond_cm) dock_fixed_ = false;
  if (!dock_fixed_) {
    double best_cost = 1e18;
    for (KickType k : {KickType::kStraight, KickType::kLeft, KickType::kRight}) {
      const double cost =
          (dock_spot(k) - robot).norm() +
          p_.turn_cost_cm_per_rad * std::abs(wrap_angle(dock_heading(k) - e.pose.theta_rad));
      if (cost < best_cost) best_cost = cost, dock_ = k;
    }
    if (ball_distance < p_.dock_fix_within_cm) dock_fixed_ = true;
  }
  const double heading = dock_heading(dock_);
  const Vec2 spot = dock_spot(dock_);

  if (ball_distance < p_.slow_zone_cm) {
    // Final approach on the ball itself: centre it laterally, creep forward only when centred.
    const Vec2 rel = e.ball_relative_cm;
    const double forward_err = rel.x - world_.grab_window_ahead_cm;
    out.walk_velocity.y_cm = std::clamp(p_.final_approach_gain_per_s * rel.y,
                                        -world_.max_sideways_cm_s, world_.max_sideways_cm_s);
    if (std::abs(rel.y) <= p_.max_lateral_offset_for_forward_cm)
      out.walk_velocity.x_cm = std::clamp(p_.final_approach_gain_per_s * forward_err,
                                          -p_.slow_speed_cm_s, p_.slow_speed_cm_s);
    else if (forward_err < p_.sidestep_back_off_within_cm)
      out.walk_velocity.x_cm = -p_.sidestep_back_off_speed_cm_s;
    out.walk_velocity.theta_rad =
        std::clamp(p_.heading_gain_per_s * wrap_angle(heading - e.pose.theta_rad),
                   -p_.final_approach_max_turn_rad_s, p_.final_approach_max_turn_rad_s);
    const double off = std::hypot(rel.x - world_.grab_window_ahead_cm, rel.y);
    settled_frames_ = off < p_.grab_tolerance_cm ? settled_frames_ + 1 : 0;
    if (settled_frames_ >= p_.grab_settle_frames) out.request = MotionRequest::kGrab;
    return;
  }
  settled_frames_ = 0;

  // Far: walk to a stand-off point behind the docking spot, detouring around the ball.
  const Vec2 standoff = spot - unit(heading) * p_.approach_standoff_cm;
  const Vec2 in_spot_frame = rotate(robot - spot, -heading);
  const bool behind = in_spot_frame.x < -p_.behind_spot_beyond_cm &&
                      std::abs(in_spot_frame.y) < std::abs(in_spot_frame.x);
  Vec2 waypoint = behind ? spot : standoff;
  const Vec2 to_wp = waypoint - robot;
  const double len2 = std::max(to_wp.squared_norm(), 1e-9);
  const double t =
      std::clamp(((ball - robot).x * to_wp.x + (ball - robot).y * to_wp.y) / len2, 0.0, 1.0);
  const Vec2 closest = robot + to_wp * t;
  if ((ball - closest).norm() < p_.ball_clearance_cm && t > 0.0 && t < 1.0) {
    // Pass the ball on one side, chosen once: the side the path already leans to.
    const Vec2 left = rotate(unit(to_wp.angle()), kPi / 2);
    if (detour_side_ == 0) {
      const Vec2 side = closest - ball;
      detour_side_ = side.x * left.x + side.y * left.y >= 0.0 ? 1 : -1;
    }
    waypoint = ball + left * (detour_side_ * (p_.ball_clearance_cm + p_.detour_margin_cm));
  } else {
    detour_side_ = 0;
  }
  const Vec2 rel = to_robot_frame(e.pose, waypoint);
  const double dist = rel.norm();
  const double speed =
      std::min(world_.max_forward_cm_s, p_.position_gain_per_s * dist + p_.min_approach_speed_cm_s);
  const Vec2 v = dist > 1e-6 ? rel * (speed / dist) : Vec2{};
  out.walk_velocity.x_cm = v.x;
  out.walk_velocity.y_cm = std::clamp(v.y, -world_.max_sideways_cm_s, world_.max_sideways_cm_s);
  // Face the direction of travel while far, the docking heading when close.
  const double desired = dist > p_.face_travel_beyond_cm ? e.pose.theta_rad + rel.angle() : heading;
  double heading_err = wrap_angle(desired - e.pose.theta_rad);
  if (std::abs(heading_err) > p_.turn_commit_beyond_rad) {
    if (turn_sign_ == 0) turn_sign_ = heading_err >= 0.0 ? 1 : -1;
    heading_err = turn_sign_ * std::abs(heading_err);
  } else {
    turn_sign_ = 0;
  }
  out.walk_velocity.theta_rad = std::clamp(p_.heading_gain_per_s * heading_err,
                                           -world_.max_turn_rad_s, world_.max_turn_rad_s);
  if (std::abs(heading_err) > p_.slow_turn_beyond_rad)
    out.walk_velocity.x_cm *= p_.turning_speed_fraction;
}

}  // namespace activesense
