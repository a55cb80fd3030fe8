// Strategy comparison: placed starts, the robot protocol's 45 episodes, the action profile, the
// tuned settings and the policy specs.
#include "evaluation/evaluation.hpp"

#include <gtest/gtest.h>

namespace activesense {
namespace {

TEST(Placement, PutsRobotAndBallWhereAsked) {
  WorldParams p;
  Rng a(3), b(3);
  const StartPlacement place{{60.0, -100.0, 1.0}, {150.0, 0.0}};
  const World placed = make_start_world(p, true, a, &place).value();
  const World drawn = make_start_world(p, true, b).value();
  EXPECT_EQ(placed.robot.pose.x_cm, 60.0);
  EXPECT_EQ(placed.robot.pose.theta_rad, 1.0);
  EXPECT_EQ(placed.ball.position_cm.x, 150.0);
  // Everything else is drawn from the same numbers.
  EXPECT_EQ(placed.bias.translation_scale, drawn.bias.translation_scale);
  EXPECT_TRUE(placed.opponent.present);
}

TEST(Evaluate, TheRobotProtocolRuns45PlacedEpisodes) {
  EXPECT_EQ(robot_protocol_robot_starts().size() * robot_protocol_ball_positions().size() *
                kRobotProtocolRuns,
            45u);
  // Every placement is within 2 m of the target goal centre (220, 0).
  for (const Pose& s : robot_protocol_robot_starts())
    EXPECT_LE(std::hypot(s.x_cm - 220.0, s.y_cm), 200.0);
  for (const Vec2& b : robot_protocol_ball_positions())
    EXPECT_LE(std::hypot(b.x - 220.0, b.y), 200.0);
  ExperimentConfig c;
  auto policy = make_always_policy(SensingAction::kLookAtBall);
  const Evaluation e = evaluate(c.episode, *policy, "ball", Protocol::kRobot, 5, 0, 2).value();
  EXPECT_EQ(e.summary.episodes, 45);
  long decisions = 0;
  for (const auto& bin : e.profile.counts) {
    decisions += bin[0];
    for (int a = 1; a < kSensingActionCount; ++a) EXPECT_EQ(bin[a], 0);
  }
  EXPECT_EQ(decisions, e.summary.transitions);
}

TEST(Evaluate, SameSeedsForEveryPolicyAndAnyThreadCount) {
  ExperimentConfig c;
  auto pointing = make_pointing_policy(c.pointing);
  const Evaluation one =
      evaluate(c.episode, *pointing, "p", Protocol::kRandomStarts, 8, 12, 1).value();
  const Evaluation two =
      evaluate(c.episode, *pointing, "p", Protocol::kRandomStarts, 8, 12, 2).value();
  EXPECT_EQ(one.summary.return_mean, two.summary.return_mean);
  EXPECT_EQ(one.profile.counts, two.profile.counts);
}

TEST(Tuning, CandidatesAndTunedSettingsApply) {
  auto pts = tune_candidates("pointing", {0.5, 2.0});
  ASSERT_TRUE(pts);
  ASSERT_EQ(pts->size(), 2u);
  ExperimentConfig c;
  ASSERT_TRUE(apply_tuned(c, pts.value()[1]));
  EXPECT_EQ(c.pointing.goal_bearing_entropy_threshold, 2.0);
  EXPECT_EQ(c.panning.goal_bearing_entropy_threshold, 1.0);
  auto greedy = tune_candidates("greedy", {});
  ASSERT_TRUE(greedy);
  EXPECT_GT(greedy->size(), 10u);
  ASSERT_TRUE(apply_tuned(c, greedy.value().back()));
  EXPECT_GT(c.greedy.goal_bearing_weight, 1.0);
  EXPECT_FALSE(tune_candidates("telepathy", {}));
  EXPECT_FALSE(apply_tuned(c, {{"pointing", {{"goal_bearing_entropy_threshold", -1.0}}}}));
  EXPECT_FALSE(apply_tuned(c, {{"pointing", {{"colour", 1}}}}));
}

TEST(PolicySpec, NamesAndErrors) {
  ExperimentConfig c;
  for (const char* spec : {"random", "ball", "panning", "pointing", "greedy", "always-marker3"})
    EXPECT_TRUE(make_policy_from_spec(spec, c)) << spec;
  EXPECT_FALSE(make_policy_from_spec("always-sky", c));
  EXPECT_FALSE(make_policy_from_spec("/nonexistent/policy.json", c));
  EXPECT_FALSE(protocol_named("moon"));
  EXPECT_FALSE(make_policy_from_spec("ball-near:/nonexistent/policy.json", c));
  EXPECT_FALSE(make_policy_from_spec("opponent-near:pointing", c));  // no opponent
  c.episode.opponent = true;
  EXPECT_FALSE(make_policy_from_spec("opponent-near:", c));
  EXPECT_FALSE(make_policy_from_spec("opponent-near:../../etc/passwd", c));
  EXPECT_FALSE(make_policy_from_spec("opponent-near:always-sky", c));
}

TEST(PolicySpec, BallNearLooksAtTheBallOnlyNearIt) {
  ExperimentConfig c;
  auto p = make_policy_from_spec("ball-near:always-marker3", c);
  ASSERT_TRUE(p) << p.error();
  Rng rng(1);
  AugmentedState s;
  s.ball_distance_cm = c.pointing.always_ball_within_cm - 1.0;
  EXPECT_EQ(p.value()->choose(s, rng), SensingAction::kLookAtBall);
  s.ball_distance_cm = c.pointing.always_ball_within_cm + 1.0;
  EXPECT_EQ(p.value()->choose(s, rng), SensingAction::kLookAtMarker3);
  EXPECT_EQ(p.value()->clone()->choose(s, rng), SensingAction::kLookAtMarker3);
}

TEST(PolicySpec, OpponentNearLooksAtTheBallOnlyWhileTheOpponentIsSeenNearIt) {
  ExperimentConfig c;
  c.episode.opponent = true;
  auto p = make_policy_from_spec("opponent-near:always-marker3", c);
  ASSERT_TRUE(p) << p.error();
  Rng rng(1);
  AugmentedState s;
  s.ball_distance_cm = 10.0;  // the ball's distance does not matter to this rule
  s.opponent_distance_cm = c.pointing.always_ball_within_cm - 1.0;
  EXPECT_EQ(p.value()->choose(s, rng), SensingAction::kLookAtBall);
  s.opponent_distance_cm = c.pointing.always_ball_within_cm + 1.0;
  EXPECT_EQ(p.value()->choose(s, rng), SensingAction::kLookAtMarker3);
  EXPECT_EQ(p.value()->clone()->choose(s, rng), SensingAction::kLookAtMarker3);
  EXPECT_NE(p.value()->name().find("opponent-near"), std::string::npos);
}

}  // namespace
}  // namespace activesense
