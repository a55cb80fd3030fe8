// The opponent as the paper describes it, in the world alone: it kicks once, the two robots cannot
// walk through each other, the ball bounces off the opponent's body, a ball the opponent kicked
// into our legs bounces (no kick-failure event) and a look blocked by the opponent is reported.
// Every loop is seeded; the messages state what was measured.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "sim/world.hpp"

namespace activesense {
namespace {

double centre_distance_cm(const World& w) {
  return (w.robot.pose.position() - w.opponent.pose.position()).norm();
}

// Our robot walks at full speed at the ball (turning toward it), the way a chasing robot would,
// so that it meets the opponent near the ball.
Commands chase_ball(const World& w) {
  Commands c;
  const Vec2 rel = to_robot_frame(w.robot.pose, w.ball.position_cm);
  c.walk_velocity = {rel.x > 0 ? 25.0 : 0.0, 0.0, std::clamp(2.0 * rel.angle(), -1.5, 1.5)};
  return c;
}

TEST(Opponent, KicksOncePerEpisodeAndThenStandsStill) {
  WorldParams p;
  const FieldGeometry f = make_field_geometry(p);
  int episodes_with_a_kick = 0, most_kicks = 0, moved_after_kick = 0;
  const int episodes = 200;
  for (int e = 0; e < episodes; ++e) {
    Rng rng(1000 + e);
    World w = make_start_world(p, true, rng).value();
    int kicks = 0;
    Pose after_kick;
    for (int frame = 0; frame < 90 * 30; ++frame) {
      const FrameResult r = step(w, p, f, Commands{}, rng);  // our robot stands still
      if (r.opponent_kicked) {
        ++kicks;
        after_kick = w.opponent.pose;
      }
    }
    if (kicks > 0) {
      ++episodes_with_a_kick;
      if (w.opponent.pose.x_cm != after_kick.x_cm || w.opponent.pose.y_cm != after_kick.y_cm)
        ++moved_after_kick;
    }
    most_kicks = std::max(most_kicks, kicks);
  }
  EXPECT_EQ(most_kicks, 1) << "most kicks of the opponent in one 90 s episode: " << most_kicks;
  // It reaches the ball in almost every episode (it only fails when our robot stands in the way).
  EXPECT_GE(episodes_with_a_kick, episodes * 9 / 10)
      << episodes_with_a_kick << " of " << episodes << " episodes had the opponent's kick";
  EXPECT_EQ(moved_after_kick, 0) << moved_after_kick << " opponents walked on after their kick";
}

TEST(Opponent, CannotWalkThroughOurRobotNorOurRobotThroughIt) {
  WorldParams p;
  const FieldGeometry f = make_field_geometry(p);
  const double contact = p.robots_contact_distance_cm();
  double min_distance = 1e9;
  int frames_in_contact = 0, kicks = 0;
  for (int e = 0; e < 200; ++e) {
    Rng rng(5000 + e);
    World w = make_start_world(p, true, rng).value();
    for (int frame = 0; frame < 30 * 30; ++frame) {
      const FrameResult r = step(w, p, f, chase_ball(w), rng);
      const double d = centre_distance_cm(w);
      min_distance = std::min(min_distance, d);
      if (d < contact + 0.5) ++frames_in_contact;
      kicks += r.opponent_kicked;
    }
  }
  EXPECT_GE(min_distance, contact - 1e-9)
      << "closest centre distance " << min_distance << " cm, two body radii " << contact << " cm";
  // The loop did put the two bodies against each other, or it tested nothing.
  EXPECT_GT(frames_in_contact, 100) << frames_in_contact << " frames with the bodies in contact";
  EXPECT_GT(kicks, 0);

  // Head on: the opponent walks at our robot standing between it and the ball, slightly off the
  // line, and slides around us to the ball; then our robot walks into the standing opponent.
  World w;
  w.opponent.present = true;
  w.opponent.pose = {-100, 0, 0};
  w.robot.pose = {0, 3, 0};
  w.ball.position_cm = {100, 0};
  Rng rng(7);
  double head_on_min = 1e9;
  bool kicked = false;
  for (int frame = 0; frame < 30 * 30 && !kicked; ++frame) {
    kicked = step(w, p, f, Commands{}, rng).opponent_kicked;
    head_on_min = std::min(head_on_min, centre_distance_cm(w));
  }
  EXPECT_TRUE(kicked) << "the opponent never got around our robot";
  EXPECT_GE(head_on_min, contact - 1e-9) << "head on: closest " << head_on_min << " cm";
  w.robot.pose.theta_rad = (w.opponent.pose.position() - w.robot.pose.position()).angle();
  Commands forward;
  forward.walk_velocity = {25.0, 0.0, 0.0};
  double walk_in_min = 1e9;
  for (int frame = 0; frame < 10 * 30; ++frame) {
    step(w, p, f, forward, rng);
    walk_in_min = std::min(walk_in_min, centre_distance_cm(w));
  }
  EXPECT_GE(walk_in_min, contact - 1e-9) << "walking into it: closest " << walk_in_min << " cm";
  EXPECT_LT(walk_in_min, contact + 1.0) << "our robot never reached the opponent";
}

TEST(Opponent, TheBallBouncesOffItsBodyLikeOffAWall) {
  WorldParams p;
  p.ball_deceleration_cm_s2 = 0.0;
  const FieldGeometry f = make_field_geometry(p);
  World w;
  w.robot.pose = {-150, 100, 0};
  w.opponent.present = true;
  w.opponent.has_kicked = true;  // standing still, so the ball meets only its body
  w.opponent.pose = {0, 0, 0};
  w.ball.position_cm = {-60, 0};
  w.ball.velocity_cm_s = {100, 0};
  Rng rng(3);
  const double contact = p.opponent_body_radius_cm + p.ball_radius_cm;
  double closest = 1e9;
  for (int frame = 0; frame < 30; ++frame) {
    step(w, p, f, Commands{}, rng);
    closest = std::min(closest, (w.ball.position_cm - w.opponent.pose.position()).norm());
  }
  EXPECT_GE(closest, contact - 1e-9) << "ball centre came to " << closest << " cm of the opponent";
  EXPECT_NEAR(w.ball.velocity_cm_s.x, -100 * p.wall_restitution, 1e-9)
      << "after the bounce the ball rolls at " << w.ball.velocity_cm_s.x << " cm/s";
  EXPECT_LT(w.ball.position_cm.x, -contact);
}

// Found in review: the opponent's body pushed a ball lying at a wall out through the wall, where
// a ball at rest stayed for good.
TEST(Opponent, ItsBodyNeverPushesTheBallThroughAWall) {
  WorldParams p;
  const FieldGeometry f = make_field_geometry(p);
  const double hx = p.half_length_cm() - p.ball_radius_cm;
  const double hy = p.half_width_cm() - p.ball_radius_cm;
  int outside = 0, cases = 0;
  for (const Vec2 at : {Vec2{0, hy}, Vec2{0, -hy}, Vec2{hx, 120}, Vec2{-hx, -120}}) {
    World w;
    w.robot.pose = {0, 0, 0};
    w.opponent.present = true;
    w.opponent.has_kicked = true;
    // The opponent's centre 10 cm from the ball on the field side (contact is 16.2 cm): the ball
    // is pushed straight at the wall.
    const Vec2 wall_normal = std::abs(at.x) == hx ? Vec2{-std::copysign(1.0, at.x), 0}
                                                  : Vec2{0, -std::copysign(1.0, at.y)};
    w.opponent.pose = {at.x + 10 * wall_normal.x, at.y + 10 * wall_normal.y, 0};
    w.ball.position_cm = at;
    Rng rng(5);
    for (int frame = 0; frame < 5; ++frame) {
      step(w, p, f, Commands{}, rng);
      ++cases;
      if (std::abs(w.ball.position_cm.x) > hx + 1e-9 || std::abs(w.ball.position_cm.y) > hy + 1e-9)
        ++outside;
    }
  }
  EXPECT_EQ(outside, 0) << outside << " of " << cases << " frames had the ball beyond a wall";
}

TEST(Opponent, OurKickIntoItsBodyBouncesOffInsteadOfScoring) {
  WorldParams p;
  OpponentState keeper;
  keeper.present = true;
  keeper.has_kicked = true;
  keeper.pose = {160, 0, kPi};
  EXPECT_TRUE(roll_kicked_ball({100, 0}, {180, 0}, p).goal);
  const KickResult blocked = roll_kicked_ball({100, 0}, {180, 0}, p, &keeper);
  EXPECT_FALSE(blocked.goal) << "the kick went through the opponent standing in the goal's way";
  // Beside the opponent the same kick still scores.
  keeper.pose = {160, 40, kPi};
  EXPECT_TRUE(roll_kicked_ball({100, 0}, {180, 0}, p, &keeper).goal);
}

TEST(Opponent, ItsKickedBallIntoOurLegsBouncesAndIsNoKickFailure) {
  WorldParams p;
  const FieldGeometry f = make_field_geometry(p);
  const auto roll_into_left_leg = [&](bool kicked_by_opponent) {
    World w;
    w.robot.pose = {0, 0, 0};
    w.ball.position_cm = {60, p.leg_lateral_cm};
    w.ball.velocity_cm_s = {-p.opponent_kick_speed_cm_s, 0};
    w.ball.kicked_by_opponent = kicked_by_opponent;
    return w;
  };
  Rng rng(11);
  World w = roll_into_left_leg(true);
  int leg_events = 0, hits = 0;
  double speed_in = 0, speed_out = 0;
  for (int frame = 0; frame < 30; ++frame) {
    const double before = w.ball.velocity_cm_s.x;
    const FrameResult r = step(w, p, f, Commands{}, rng);
    leg_events += r.event == FrameEvent::kLegsTouchedBall;
    if (r.opponent_ball_hit_robot)
      ++hits, speed_in = -before, speed_out = w.ball.velocity_cm_s.norm();
  }
  EXPECT_EQ(leg_events, 0) << "the opponent's ball into our legs raised " << leg_events
                           << " kick-failure events";
  EXPECT_EQ(hits, 1) << "the ball met our body " << hits << " times";
  EXPECT_GT(w.ball.velocity_cm_s.x, 0.0) << "no bounce: vx " << w.ball.velocity_cm_s.x;
  EXPECT_NEAR(speed_out, p.wall_restitution * speed_in, 2.0)
      << "bounced at " << speed_out << " cm/s from " << speed_in;

  // The same ball, moved by nobody's kick (our robot's own approach), is still the paper's case 3.
  World ours = roll_into_left_leg(false);
  bool failure = false;
  for (int frame = 0; frame < 30 && !failure; ++frame)
    failure = step(ours, p, f, Commands{}, rng).event == FrameEvent::kLegsTouchedBall;
  EXPECT_TRUE(failure);
}

TEST(Opponent, ALookBlockedByItsBodyIsReportedOnlyWhenTheOpponentIsSeen) {
  WorldParams p;
  p.false_positive_probability = 0.0;
  const FieldGeometry f = make_field_geometry(p);
  const auto look = [&](Vec2 ball, double opponent_detection) {
    WorldParams q = p;
    q.opponent_detection_probability = opponent_detection;
    World w;
    w.robot.pose = {0, 0, 0};
    w.opponent.present = true;
    w.opponent.has_kicked = true;
    w.opponent.pose = {60, 0, kPi};
    w.ball.position_cm = ball;
    Commands c;
    c.tilt_rad = -std::atan2(p.camera_height_cm, ball.norm());
    c.head_tracks_ball = true;
    c.target_pan_rad = ball.angle();
    w.robot.pan_rad = ball.angle();
    w.robot.tilt_rad = c.tilt_rad;
    Rng rng(17);
    int hidden = 0, ball_seen = 0;
    for (int frame = 0; frame < 100; ++frame) {
      const FrameResult r = step(w, q, f, c, rng);
      hidden += r.observation.ball_hidden_by_opponent;
      for (int k = 0; k < r.observation.detection_count; ++k)
        ball_seen += r.observation.detections[k].object == ObjectId::kBall;
    }
    return std::pair{hidden, ball_seen};
  };
  const auto [behind_hidden, behind_seen] = look({120, 0}, 1.0);
  EXPECT_EQ(behind_hidden, 100) << "ball behind a seen opponent: " << behind_hidden << "/100";
  EXPECT_EQ(behind_seen, 0);
  // The robot cannot know what it did not see: an undetected opponent reports nothing.
  EXPECT_EQ(look({120, 0}, 0.0).first, 0);
  // A ball beside the opponent, in the view and seen, is not hidden.
  const auto [beside_hidden, beside_seen] = look({100, 40}, 1.0);
  EXPECT_EQ(beside_hidden, 0);
  EXPECT_GT(beside_seen, 50);
}

}  // namespace
}  // namespace activesense
