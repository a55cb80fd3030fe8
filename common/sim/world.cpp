// The world step: head, walking with biased noisy odometry, ball physics and contacts, opponent,
// camera. Decisions the spec leaves open are commented where they are made.
#include "sim/world.hpp"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <sstream>
#include <string>

namespace activesense {
namespace {

double clamp_abs(double v, double limit) { return std::clamp(v, -limit, limit); }

double approach(double current, double target, double max_change) {
  return current + std::clamp(target - current, -max_change, max_change);
}

bool inside_square(Vec2 p, Vec2 centre, double half) {
  return std::abs(p.x - centre.x) <= half && std::abs(p.y - centre.y) <= half;
}

// Does the segment from `from` to `to` pass through the disc before reaching `to`?
bool segment_hits_disc(Vec2 from, Vec2 to, Vec2 centre, double radius) {
  const Vec2 d = to - from;
  const double len2 = d.squared_norm();
  if (len2 <= 0.0) return false;
  const double t = std::clamp(((centre - from).x * d.x + (centre - from).y * d.y) / len2, 0.0, 1.0);
  if (t >= 1.0) return false;
  const Vec2 closest = from + d * t;
  return (centre - closest).norm() < radius;
}

// Bodies are solid: the robots meet as discs of opponent_body_radius_cm each (the opponent has our
// body; the disc is the one that hides what lies behind it). A body that would overlap the other
// slides radially out of it; when that would leave the walls' box it stays where it was, which was
// clear of the other body.
Vec2 keep_clear_of(Vec2 before, Vec2 moved, Vec2 other, const WorldParams& p) {
  const double contact = p.robots_contact_distance_cm();
  const Vec2 away = moved - other;
  if (away.norm() >= contact) return moved;
  const Vec2 dir = away.norm() > 1e-9 ? away * (1.0 / away.norm()) : unit((before - other).angle());
  const Vec2 slid = other + dir * contact;
  const double mx = p.half_length_cm() - p.body_width_cm / 2.0;
  const double my = p.half_width_cm() - p.body_width_cm / 2.0;
  if (std::abs(slid.x) > mx || std::abs(slid.y) > my) return before;
  return slid;
}

// A ball meeting a body as it meets a wall: outward normal n (unit) at the contact, the body's
// velocity; the normal part of the relative velocity reverses, both parts scale by the restitution.
Vec2 bounce_velocity(Vec2 ball_v, Vec2 body_v, Vec2 n, double restitution) {
  const Vec2 rel = ball_v - body_v;
  const double vn = rel.x * n.x + rel.y * n.y;
  if (vn >= 0.0) return ball_v;  // already leaving the body
  const Vec2 tangential = rel - n * vn;
  return body_v + (tangential - n * vn) * restitution;
}

void move_robot(World& w, const WorldParams& p, const Commands& c, Rng& rng, Pose& odometry) {
  const double dt = p.frame_dt_s();
  RobotState& r = w.robot;
  // Velocity commands are clamped to the walking limits and reached with bounded acceleration.
  const double vx = clamp_abs(c.walk_velocity.x_cm, p.max_forward_cm_s);
  const double vy = clamp_abs(c.walk_velocity.y_cm, p.max_sideways_cm_s);
  const double om = clamp_abs(c.walk_velocity.theta_rad, p.max_turn_rad_s);
  r.velocity.x_cm = approach(r.velocity.x_cm, vx, p.max_linear_accel_cm_s2 * dt);
  r.velocity.y_cm = approach(r.velocity.y_cm, vy, p.max_linear_accel_cm_s2 * dt);
  r.velocity.theta_rad = approach(r.velocity.theta_rad, om, p.max_turn_accel_rad_s2 * dt);

  odometry = {r.velocity.x_cm * dt, r.velocity.y_cm * dt, r.velocity.theta_rad * dt};
  const double dist_cm = std::hypot(odometry.x_cm, odometry.y_cm);
  const double dist_m = dist_cm / 100.0;
  const double turn = std::abs(odometry.theta_rad);
  // Random-walk noise: variance linear in distance walked and angle turned.
  const double along = rng.normal() * p.odometry_along_sd_cm_per_m * std::sqrt(dist_m);
  const double across = rng.normal() * p.odometry_across_sd_cm_per_m * std::sqrt(dist_m);
  const double heading = rng.normal() * p.odometry_heading_sd_rad_per_m * std::sqrt(dist_m) +
                         rng.normal() * p.odometry_turn_sd_per_rad * std::sqrt(turn);
  Vec2 dir = dist_cm > 1e-12 ? Vec2{odometry.x_cm / dist_cm, odometry.y_cm / dist_cm} : Vec2{1, 0};
  Pose truth;
  truth.x_cm = odometry.x_cm * w.bias.translation_scale + along * dir.x - across * dir.y;
  truth.y_cm = odometry.y_cm * w.bias.translation_scale + along * dir.y + across * dir.x;
  truth.theta_rad =
      odometry.theta_rad * w.bias.turn_scale + w.bias.heading_drift_rad_per_m * dist_m + heading;
  const Vec2 before = r.pose.position();
  r.pose = compose(r.pose, truth);
  // The walls and the opponent's body stop the body; the legs still report the commanded motion.
  const double mx = p.half_length_cm() - p.body_width_cm / 2.0;
  const double my = p.half_width_cm() - p.body_width_cm / 2.0;
  r.pose.x_cm = std::clamp(r.pose.x_cm, -mx, mx);
  r.pose.y_cm = std::clamp(r.pose.y_cm, -my, my);
  if (w.opponent.present) {
    const Vec2 at = keep_clear_of(before, r.pose.position(), w.opponent.pose.position(), p);
    r.pose.x_cm = at.x;
    r.pose.y_cm = at.y;
  }
}

void move_head(World& w, const WorldParams& p, const Commands& c) {
  const double dt = p.frame_dt_s();
  const double target = clamp_abs(c.target_pan_rad, p.pan_limit_rad);
  const double next = approach(w.robot.pan_rad, target, p.max_pan_speed_rad_s * dt);
  w.robot.pan_velocity_rad_s = (next - w.robot.pan_rad) / dt;
  w.robot.pan_rad = next;
  w.robot.tilt_rad = c.tilt_rad;
}

Vec2 grab_point(const RobotState& r, const WorldParams& p) {
  return to_field_frame(r.pose, {p.grab_window_ahead_cm, 0.0});
}

// An opponent's ball against our robot: the body, legs included, is a box in ball-centre
// coordinates, from the back of the body to the grab window's centre depth (legs and chest, so
// a ball stopped by the front lies where a grab can close on it), as wide as the body, both
// widened by the ball radius. The ball leaves through the nearest face with the wall rule (normal
// part reversed, both parts times wall_restitution, relative to the walking body); it stays the
// opponent's ball (a bounce off our body and a wall back into our legs is still its kick).
// Returns whether the ball met the body.
bool bounce_off_our_body(World& w, const WorldParams& p, Vec2 rel) {
  BallState& b = w.ball;
  const RobotState& r = w.robot;
  const double back = -(p.body_length_cm / 2.0 + p.ball_radius_cm);
  const double front = p.grab_window_ahead_cm;
  const double side = p.body_width_cm / 2.0 + p.ball_radius_cm;
  if (rel.x <= back || rel.x >= front || std::abs(rel.y) >= side) return false;
  const double to_front = front - rel.x, to_back = rel.x - back, to_side = side - std::abs(rel.y);
  Vec2 n{1.0, 0.0};
  Vec2 pushed = rel;
  if (to_front <= to_back && to_front <= to_side) {
    pushed.x = front;
  } else if (to_back <= to_side) {
    pushed.x = back;
    n = {-1.0, 0.0};
  } else {
    pushed.y = std::copysign(side, rel.y);
    n = {0.0, std::copysign(1.0, rel.y)};
  }
  b.position_cm = to_field_frame(r.pose, pushed);
  const Vec2 body_v = rotate({r.velocity.x_cm, r.velocity.y_cm}, r.pose.theta_rad);
  b.velocity_cm_s =
      bounce_velocity(b.velocity_cm_s, body_v, rotate(n, r.pose.theta_rad), p.wall_restitution);
  return true;
}

// The ball against the opponent's body, a disc of opponent_body_radius_cm, as against a wall. The
// ball it has just kicked passes out of the disc first: the paper's kick direction is uniform, and
// a robot kicking backward would turn with the ball, which the model folds into the kick frame.
void ball_meets_opponent(World& w, const WorldParams& p) {
  BallState& b = w.ball;
  const OpponentState& o = w.opponent;
  if (!o.present || b.held) return;
  const double contact = p.opponent_body_radius_cm + p.ball_radius_cm;
  const Vec2 away = b.position_cm - o.pose.position();
  const double d = away.norm();
  if (b.leaving_opponent) {
    if (d >= contact) b.leaving_opponent = false;
    return;
  }
  if (d >= contact) return;
  const Vec2 n = d > 1e-9 ? away * (1.0 / d) : unit(o.pose.theta_rad);
  b.position_cm = o.pose.position() + n * contact;
  b.velocity_cm_s = bounce_velocity(b.velocity_cm_s, {}, n, p.wall_restitution);
  // An opponent walking onto a ball at a wall would push it through the wall (and a ball at rest
  // outside is never brought back): the wall wins, the ball is squeezed against it.
  const double hx = p.half_length_cm() - p.ball_radius_cm;
  const double hy = p.half_width_cm() - p.ball_radius_cm;
  b.position_cm.x = std::clamp(b.position_cm.x, -hx, hx);
  b.position_cm.y = std::clamp(b.position_cm.y, -hy, hy);
}

// Ball against the robot body. Returns kLegsTouchedBall when the ball centre enters a front-leg
// square: the squares are the legs' contact zones for the ball centre (ball radius included).
// A ball the opponent kicked meets our robot as it meets a wall (see bounce_off_our_body) and
// raises no event: the paper's case 3 is our robot failing to grab, not its being hit.
FrameEvent ball_contacts(World& w, const WorldParams& p, bool& opponent_ball_hit) {
  BallState& b = w.ball;
  if (b.held) return FrameEvent::kNone;
  const RobotState& r = w.robot;
  const Vec2 rel = to_robot_frame(r.pose, b.position_cm);
  // The opponent's ball is a collision while it rolls faster than our robot can move a ball (its
  // top walking speed times the push ratio); slower, our robot walked into it: the usual rules.
  const double our_fastest_push_cm_s =
      std::hypot(p.max_forward_cm_s, p.max_sideways_cm_s) * p.body_push_speed_ratio;
  if (b.kicked_by_opponent && b.velocity_cm_s.norm() > our_fastest_push_cm_s) {
    opponent_ball_hit = bounce_off_our_body(w, p, rel);
    return FrameEvent::kNone;
  }
  const double leg_half = p.leg_size_cm / 2.0;
  for (double side : {1.0, -1.0}) {
    if (inside_square(rel, {p.leg_ahead_cm, side * p.leg_lateral_cm}, leg_half))
      return FrameEvent::kLegsTouchedBall;
  }
  const double inner = p.leg_lateral_cm - leg_half;
  Vec2 pushed = rel;
  if (std::abs(rel.y) < inner && rel.x < p.grab_window_ahead_cm &&
      rel.x > -p.body_length_cm / 2.0) {
    // The chest between the legs: the ball rests against it at the grab window's centre depth.
    pushed.x = p.grab_window_ahead_cm;
  } else {
    const double hx = p.body_length_cm / 2.0 + p.ball_radius_cm;
    const double hy = p.body_width_cm / 2.0 + p.ball_radius_cm;
    const bool behind_legs = rel.x < p.leg_ahead_cm - leg_half;
    if (behind_legs && std::abs(rel.x) < hx && std::abs(rel.y) < hy) {
      // Push the ball out through the nearest side of the body.
      const double out_y = hy - std::abs(rel.y), out_x = hx - std::abs(rel.x);
      if (out_y < out_x)
        pushed.y = std::copysign(hy, rel.y);
      else
        pushed.x = std::copysign(hx, rel.x);
    }
  }
  if (pushed.x != rel.x || pushed.y != rel.y) {
    b.kicked_by_opponent = false;  // our robot moved it
    b.position_cm = to_field_frame(r.pose, pushed);
    // The ball leaves with the body's velocity at the contact.
    const Vec2 v = rotate({r.velocity.x_cm, r.velocity.y_cm}, r.pose.theta_rad);
    b.velocity_cm_s = v * p.body_push_speed_ratio;
  }
  return FrameEvent::kNone;
}

FrameEvent handle_request(World& w, const WorldParams& p, const Commands& c, Rng& rng,
                          Vec2& kick_velocity) {
  BallState& b = w.ball;
  const RobotState& r = w.robot;
  switch (c.request) {
    case MotionRequest::kNone:
      return FrameEvent::kNone;
    case MotionRequest::kGrab: {
      if (b.held) return FrameEvent::kGrabbed;
      const Vec2 rel = to_robot_frame(r.pose, b.position_cm);
      if (inside_square(rel, {p.grab_window_ahead_cm, 0.0}, p.grab_window_size_cm / 2.0)) {
        b.held = true;
        b.velocity_cm_s = {};
        b.kicked_by_opponent = false;
        b.leaving_opponent = false;
        return FrameEvent::kGrabbed;
      }
      // A grab that closes on nothing nudges a ball lying in front of the chin forward.
      if (rel.x > 0 && rel.x < p.grab_window_ahead_cm + p.grab_miss_nudge_reach_cm &&
          std::abs(rel.y) < p.grab_miss_nudge_half_width_cm) {
        b.velocity_cm_s = unit(r.pose.theta_rad) * p.grab_miss_nudge_speed_cm_s;
        b.kicked_by_opponent = false;  // our robot moved it
      }
      return FrameEvent::kGrabMissed;
    }
    case MotionRequest::kKickStraight:
    case MotionRequest::kKickLeft:
    case MotionRequest::kKickRight: {
      if (!b.held) return FrameEvent::kNone;
      b.held = false;
      if (rng.bernoulli(p.kick_failure_probability)) return FrameEvent::kKickFailed;
      const bool straight = c.request == MotionRequest::kKickStraight;
      const double offset =
          straight ? 0.0 : (c.request == MotionRequest::kKickLeft ? kPi / 2 : -kPi / 2);
      const double nominal = straight ? p.straight_kick_speed_cm_s : p.head_kick_speed_cm_s;
      const double speed = nominal * (1.0 + p.kick_speed_relative_sd * rng.normal());
      const double dir = r.pose.theta_rad + offset + p.kick_direction_sd_rad * rng.normal();
      kick_velocity = unit(dir) * std::max(0.0, speed);
      b.position_cm = grab_point(r, p);
      b.velocity_cm_s = kick_velocity;
      return FrameEvent::kKicked;
    }
  }
  return FrameEvent::kNone;
}

// The paper's opponent "moves straight to the ball and kicks it as soon as it reaches it": once.
// After its kick it stands still where it kicked (the paper describes no second approach; a still
// opponent keeps hiding and blocking what lies behind it). Our robot's body stops it (it slides
// around it). Returns whether it kicked in this frame.
bool move_opponent(World& w, const WorldParams& p, Rng& rng) {
  OpponentState& o = w.opponent;
  if (!o.present || o.has_kicked) return false;
  const double dt = p.frame_dt_s();
  const Vec2 nose = to_field_frame(o.pose, {p.grab_window_ahead_cm, 0.0});
  const Vec2 to_ball = w.ball.position_cm - nose;
  if (!w.ball.held && to_ball.norm() <= p.opponent_reach_cm) {
    // The opponent kicks in a uniformly random direction as soon as it reaches the ball.
    w.ball.velocity_cm_s = unit(rng.uniform(-kPi, kPi)) * p.opponent_kick_speed_cm_s;
    w.ball.kicked_by_opponent = true;
    w.ball.leaving_opponent = true;
    o.has_kicked = true;
    return true;
  }
  const Vec2 rel = w.ball.position_cm - o.pose.position();
  o.pose.theta_rad = rel.angle();
  const double step =
      std::min(p.opponent_speed_cm_s * dt, std::max(0.0, rel.norm() - p.grab_window_ahead_cm));
  const Vec2 before = o.pose.position();
  const Vec2 moved = before + unit(o.pose.theta_rad) * step;
  const Vec2 at = keep_clear_of(before, moved, w.robot.pose.position(), p);
  o.pose.x_cm = at.x;
  o.pose.y_cm = at.y;
  return false;
}

void add_detection(FrameObservation& obs, const Detection& d) {
  if (obs.detection_count < static_cast<int>(obs.detections.size()))
    obs.detections[obs.detection_count++] = d;
}

void observe(const World& w, const WorldParams& p, const FieldGeometry& field, const Commands& c,
             Rng& rng, FrameObservation& obs) {
  const RobotState& r = w.robot;
  obs.pan_rad = r.pan_rad;
  obs.blurred = std::abs(r.pan_velocity_rad_s) > p.motion_blur_pan_speed_rad_s;
  if (obs.blurred) return;
  const Vec2 eye = r.pose.position();
  const auto occluded = [&](Vec2 target) {
    return w.opponent.present &&
           segment_hits_disc(eye, target, w.opponent.pose.position(), p.opponent_body_radius_cm);
  };
  const auto measure = [&](ObjectId id, Vec2 target, double range_sd, double bearing_sd) {
    const Vec2 rel = to_robot_frame(r.pose, target);
    const double range =
        std::clamp(rel.norm() + range_sd * rng.normal(), p.min_range_cm, p.max_range_cm);
    add_detection(obs, {id, range, wrap_angle(rel.angle() + bearing_sd * rng.normal()), false});
  };

  // Ball (on the floor: its contact point must be inside the vertical field of view).
  const bool ball_in_view = !w.ball.held && object_in_view(w, p, w.ball.position_cm, 0.0, 0.0);
  const bool ball_behind_opponent = ball_in_view && occluded(w.ball.position_cm);
  if (ball_in_view && !ball_behind_opponent) {
    const double d_cm = (w.ball.position_cm - eye).norm();
    const double pd = std::max(p.ball_detection_probability_min,
                               p.ball_detection_probability_at_0m -
                                   p.ball_detection_probability_loss_per_m * d_cm / 100.0);
    if (rng.bernoulli(pd)) {
      const double range_sd =
          std::sqrt(p.ball_range_variance_cm2 + p.ball_range_variance_per_cm * d_cm);
      measure(ObjectId::kBall, w.ball.position_cm, range_sd, p.ball_bearing_sd_rad);
    }
  }
  const bool landmarks_hidden =
      c.head_tracks_ball &&
      (w.ball.position_cm - eye).norm() < p.landmarks_hidden_when_tracking_ball_within_cm;
  if (!landmarks_hidden) {
    for (int i = 0; i < kLandmarkCount; ++i) {
      const bool goal = i >= 6;
      const double low = goal ? 0.0 : p.marker_band_low_cm;
      const double high = goal ? p.goal_height_cm : p.marker_band_high_cm;
      const Vec2 at = field.landmark_cm[i];
      if (!object_in_view(w, p, at, low, high) || occluded(at)) continue;
      if (!rng.bernoulli(p.landmark_detection_probability)) continue;
      measure(landmark_object(i), at, goal ? p.goal_range_sd_cm : p.marker_range_sd_cm,
              goal ? p.goal_bearing_sd_rad : p.marker_bearing_sd_rad);
    }
  }
  if (w.opponent.present &&
      object_in_view(w, p, w.opponent.pose.position(), 0.0, p.opponent_height_cm) &&
      rng.bernoulli(p.opponent_detection_probability)) {
    measure(ObjectId::kOpponent, w.opponent.pose.position(), p.marker_range_sd_cm,
            p.marker_bearing_sd_rad);
    obs.ball_hidden_by_opponent = ball_behind_opponent;
  }
  // A false positive: a random object reported somewhere inside the field of view.
  if (rng.bernoulli(p.false_positive_probability)) {
    const auto id = static_cast<ObjectId>(rng.below(kLandmarkCount + 1));
    const double bearing = r.pan_rad + rng.uniform(-0.5, 0.5) * p.camera_hfov_rad;
    add_detection(obs, {id, rng.uniform(p.min_range_cm, p.false_positive_max_range_cm),
                        wrap_angle(bearing), true});
  }
}

}  // namespace

FieldGeometry make_field_geometry(const WorldParams& p) {
  FieldGeometry g;
  const double hx = p.half_length_cm(), hy = p.half_width_cm();
  g.landmark_cm = {Vec2{-hx, hy}, Vec2{0, hy},   Vec2{hx, hy}, Vec2{-hx, -hy},
                   Vec2{0, -hy},  Vec2{hx, -hy}, Vec2{hx, 0},  Vec2{-hx, 0}};
  return g;
}

namespace {

std::string number_text(double v) {
  std::ostringstream os;
  os << std::setprecision(6) << v;
  return os.str();
}

}  // namespace

Result<World> make_start_world(const WorldParams& p, bool with_opponent, Rng& rng,
                               const StartPlacement* placement) {
  World w;
  const double hx = p.half_length_cm(), hy = p.half_width_cm();
  const auto uniform_point = [&](double margin) {
    return Vec2{rng.uniform(-hx + margin, hx - margin), rng.uniform(-hy + margin, hy - margin)};
  };
  const auto gave_up = [&](const char* what) {
    return Result<World>::failure(
        "no start placement for the " + std::string(what) + " in " +
        std::to_string(kMaxStartPlacementTries) +
        " draws: world.ball_start_min_robot_distance_cm (" +
        number_text(p.ball_start_min_robot_distance_cm) +
        ") leaves too little room on the field (world.field_length_cm, world.field_width_cm and "
        "the start wall distances)");
  };
  Vec2 rp = uniform_point(p.start_min_wall_distance_cm);
  w.robot.pose = {rp.x, rp.y, rng.uniform(-kPi, kPi)};
  int tries = 0;
  do {
    if (++tries > kMaxStartPlacementTries) return gave_up("ball");
    w.ball.position_cm = uniform_point(p.ball_start_min_wall_distance_cm);
  } while ((w.ball.position_cm - rp).norm() < p.ball_start_min_robot_distance_cm);
  if (placement != nullptr) {
    w.robot.pose = placement->robot;
    w.ball.position_cm = placement->ball_cm;
    rp = {placement->robot.x_cm, placement->robot.y_cm};
  }
  w.bias.heading_drift_rad_per_m = p.bias_heading_drift_sd_rad_per_m * rng.normal();
  w.bias.translation_scale = 1.0 + p.bias_translation_scale_sd * rng.normal();
  w.bias.turn_scale = 1.0 + p.bias_turn_scale_sd * rng.normal();
  if (with_opponent) {
    w.opponent.present = true;
    Vec2 op;
    tries = 0;
    do {
      if (++tries > kMaxStartPlacementTries) return gave_up("opponent");
      op = uniform_point(p.start_min_wall_distance_cm);
    } while ((op - w.ball.position_cm).norm() < p.ball_start_min_robot_distance_cm ||
             (op - rp).norm() < p.opponent_start_min_robot_distance_cm());
    w.opponent.pose = {op.x, op.y, rng.uniform(-kPi, kPi)};
  }
  return w;
}

bool object_in_view(const World& w, const WorldParams& p, Vec2 object_cm, double low_cm,
                    double high_cm) {
  const RobotState& r = w.robot;
  const Vec2 rel = to_robot_frame(r.pose, object_cm);
  const double d = rel.norm();
  if (d < 1e-6) return false;
  if (std::abs(wrap_angle(rel.angle() - r.pan_rad)) > p.camera_hfov_rad / 2.0) return false;
  const double lo = std::atan2(low_cm - p.camera_height_cm, d);
  const double hi = std::atan2(high_cm - p.camera_height_cm, d);
  const double half_v = p.camera_vfov_rad / 2.0;
  return hi >= r.tilt_rad - half_v && lo <= r.tilt_rad + half_v;
}

int roll_ball(BallState& b, const WorldParams& p, double dt) {
  if (b.held) return 0;
  const double speed = b.velocity_cm_s.norm();
  if (speed <= 0.0) return 0;
  const double new_speed = std::max(0.0, speed - p.ball_deceleration_cm_s2 * dt);
  const Vec2 v_mean = b.velocity_cm_s * (0.5 * (speed + new_speed) / speed);
  b.position_cm += v_mean * dt;
  b.velocity_cm_s = b.velocity_cm_s * (new_speed / speed);
  const double hx = p.half_length_cm() - p.ball_radius_cm;
  const double hy = p.half_width_cm() - p.ball_radius_cm;
  if (std::abs(b.position_cm.x) > hx) {
    const double goal_half = p.goal_width_cm / 2.0 - p.ball_radius_cm;
    if (std::abs(b.position_cm.y) < goal_half) {
      const int which = b.position_cm.x > 0 ? 1 : -1;
      b.velocity_cm_s = {};
      return which;
    }
    b.position_cm.x = std::copysign(2 * hx, b.position_cm.x) - b.position_cm.x;
    b.velocity_cm_s.x = -b.velocity_cm_s.x * p.wall_restitution;
    b.velocity_cm_s.y *= p.wall_restitution;
  }
  if (std::abs(b.position_cm.y) > hy) {
    b.position_cm.y = std::copysign(2 * hy, b.position_cm.y) - b.position_cm.y;
    b.velocity_cm_s.y = -b.velocity_cm_s.y * p.wall_restitution;
    b.velocity_cm_s.x *= p.wall_restitution;
  }
  return 0;
}

KickResult roll_kicked_ball(Vec2 position, Vec2 velocity, const WorldParams& p,
                            const OpponentState* opponent) {
  KickResult result;
  World w;  // only the ball and the opponent take part
  if (opponent != nullptr) w.opponent = *opponent;
  BallState& b = w.ball;
  b = {position, velocity, false};
  const double dt = p.frame_dt_s();
  const double line_x = p.half_length_cm();
  bool reached_line = false;
  for (int i = 0; i < 100000 && b.velocity_cm_s.squared_norm() > 0.0; ++i) {
    const double vx_before = b.velocity_cm_s.x;
    const int goal = roll_ball(b, p, dt);
    ball_meets_opponent(w, p);
    if (goal == 1) {
      result.goal = true;
      result.miss_distance_cm = 0.0;
      return result;
    }
    if (goal == -1) return result;  // own goal: a miss that never reached the target line
    // Bouncing back off the target end wall means the ball reached the goal line.
    if (vx_before > 0.0 && b.velocity_cm_s.x < 0.0 && b.position_cm.x > 0.0) reached_line = true;
  }
  if (reached_line && velocity.x > 0.0) {
    // Miss distance along the goal line, from the straight-line path of the kick.
    const double y = position.y + velocity.y * (line_x - position.x) / velocity.x;
    result.miss_distance_cm = std::max(0.0, std::abs(y) - p.goal_width_cm / 2.0);
  }
  return result;
}

FrameResult step(World& w, const WorldParams& p, const FieldGeometry& field, const Commands& c,
                 Rng& rng) {
  FrameResult out;
  move_head(w, p, c);
  out.event = handle_request(w, p, c, rng, out.kick_velocity_cm_s);
  if (out.event == FrameEvent::kKickFailed) return out;
  move_robot(w, p, c, rng, out.observation.odometry);
  if (w.ball.held) {
    w.ball.position_cm = grab_point(w.robot, p);
  } else {
    roll_ball(w.ball, p, p.frame_dt_s());
    // A ball at rest is nobody's kick any more.
    if (w.ball.velocity_cm_s.squared_norm() == 0.0) w.ball.kicked_by_opponent = false;
  }
  ball_meets_opponent(w, p);
  out.opponent_kicked = move_opponent(w, p, rng);
  if (out.event == FrameEvent::kNone || out.event == FrameEvent::kGrabMissed) {
    const FrameEvent contact = ball_contacts(w, p, out.opponent_ball_hit_robot);
    if (contact != FrameEvent::kNone) out.event = contact;
  }
  observe(w, p, field, c, rng, out.observation);
  ++w.frame;
  return out;
}

}  // namespace activesense
