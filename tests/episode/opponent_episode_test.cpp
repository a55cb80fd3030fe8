// The opponent in whole episodes (test (4) of issue 14), read from the episodes' frame traces over
// many seeded episodes of two strategies: it kicks at most once, its body never overlaps ours, its
// kicked ball rolling into our legs ends no episode as a kick failure, and a look at the ball
// blocked by its body does not count toward the three-blind-looks rule. The messages state what
// was measured.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "config/experiment_config.hpp"
#include "episode/batch.hpp"
#include "episode/episode.hpp"

namespace activesense {
namespace {

struct Measured {
  int episodes = 0;
  int episodes_with_a_kick = 0;
  int most_kicks = 0;
  int kick_decision_mismatches = 0;
  double min_centre_distance_cm = 1e9;
  int opponent_ball_hits = 0;           // frames the opponent's ball met our body
  int kick_failures = 0;                // episodes ended as the paper's case 3
  int fast_ball_leg_failures = 0;       // ... by the opponent's ball arriving fast
  int slow_opponent_ball_failures = 0;  // ... by the opponent's ball, slowed to walking pace
  int blocked_looks = 0;  // ball looks without a ball but with the opponent in its way
  int blocked_looks_counted_blind = 0;  // ... after which the blind-look run did not restart
  int saved_from_blind_rule = 0;        // episodes the old rule (blocked = blind) would have ended
  int lost_balls = 0;
};

Vec2 vec(const nlohmann::json& j) { return {j[0].get<double>(), j[1].get<double>()}; }

void measure(const std::string& trace, const EpisodeResult& result, const WorldParams& wp,
             const EpisodeParams& ep, Measured& m) {
  std::istringstream in(trace);
  std::string line;
  int kicks = 0;
  int decision = -1, kick_decision = -1;
  std::vector<nlohmann::json> frames;
  // Per decision: looked at the ball, saw it, saw the opponent in its way.
  bool looking = false, seen = false, hidden = false, check_reset = false;
  int old_rule_run = 0;
  bool old_rule_ended = false;
  const auto close_decision = [&]() {
    if (looking && !seen && hidden) {
      ++m.blocked_looks;
      check_reset = true;
    }
    const bool old_blind = looking && !seen;  // blocked looks counted as blind (before #14)
    old_rule_run = old_blind ? old_rule_run + 1 : 0;
    if (old_rule_run >= ep.lost_ball_after_blind_looks) old_rule_ended = true;
  };
  bool first_decision = true;
  while (std::getline(in, line)) {
    const nlohmann::json j = nlohmann::json::parse(line);
    if (j.contains("decision")) {
      if (!first_decision) close_decision();
      first_decision = false;
      ++decision;
      looking = j["action"] == "ball";
      seen = hidden = false;
      continue;
    }
    if (check_reset) {
      if (j["blind_ball_looks"].get<int>() != 0) ++m.blocked_looks_counted_blind;
      check_reset = false;
    }
    kicks += j["opponent_kicked"].get<bool>();
    if (j["opponent_kicked"].get<bool>() && kick_decision < 0) kick_decision = decision;
    m.opponent_ball_hits += j["opponent_ball_hit_robot"].get<bool>();
    hidden |= j["ball_hidden_by_opponent"].get<bool>();
    for (const auto& d : j["detections"]) seen |= d["object"].get<int>() == 0;
    const double dist = (vec(j["true_pose"]) - vec(j["true_opponent"])).norm();
    m.min_centre_distance_cm = std::min(m.min_centre_distance_cm, dist);
    frames.push_back(j);
  }
  ++m.episodes;
  // The episode records the decision of the kick, as its trace shows it.
  m.kick_decision_mismatches += result.opponent_kick_decision != kick_decision;
  m.most_kicks = std::max(m.most_kicks, kicks);
  m.episodes_with_a_kick += kicks > 0;
  if (!old_rule_ended) {
    // This episode was not ended by the blind-look rule of before; nothing saved.
  } else if (result.outcome != Outcome::kLostBall) {
    ++m.saved_from_blind_rule;
  }
  m.lost_balls += result.outcome == Outcome::kLostBall;
  if (result.outcome == Outcome::kKickFailure && frames.size() >= 2) {
    ++m.kick_failures;
    const auto& last = frames.back();
    if (last["event"].get<int>() == static_cast<int>(FrameEvent::kLegsTouchedBall)) {
      // The ball's true velocity in the frame before the contact, read apart from the world's own
      // bookkeeping of whose ball it is: nothing of ours moves a ball faster than our fastest push
      // (walking pushes are capped at it, a missed grab nudges it slower, our kick ends the
      // episode), so a faster ball into our legs can only be the opponent's kick, which must
      // bounce off us, not end the episode.
      // The world rolls the ball (friction) before it meets the legs, so the speed it arrives at is
      // that frame's less one frame's slowing: a ball trapped between the two robots arrived at
      // 29.87 cm/s from 30.54 before (the limit is 30.50), the world's "walking into it".
      const auto& b = frames[frames.size() - 2];
      const double speed = std::max(
          0.0, vec(b["true_ball_velocity"]).norm() - wp.ball_deceleration_cm_s2 * wp.frame_dt_s());
      const double our_fastest_push_cm_s =
          std::hypot(wp.max_forward_cm_s, wp.max_sideways_cm_s) * wp.body_push_speed_ratio;
      if (speed > our_fastest_push_cm_s) ++m.fast_ball_leg_failures;
      if (b["ball_kicked_by_opponent"].get<bool>() && speed <= our_fastest_push_cm_s)
        ++m.slow_opponent_ball_failures;
    }
  }
}

Measured run(SensingPolicy& policy, std::uint64_t seed, int episodes) {
  EpisodeConfig c;
  c.opponent = true;
  Measured m;
  for (int e = 0; e < episodes; ++e) {
    std::ostringstream trace;
    const auto r = run_episode(c, policy, episode_seed(seed, e), TraceOptions{&trace});
    EXPECT_TRUE(r) << r.error();
    if (!r) continue;
    measure(trace.str(), r.value(), c.world, c.episode, m);
  }
  return m;
}

void expect_the_papers_opponent(const Measured& m, const char* who) {
  const WorldParams wp;
  SCOPED_TRACE(who);
  EXPECT_EQ(m.most_kicks, 1) << "most opponent kicks in one episode: " << m.most_kicks;
  EXPECT_EQ(m.kick_decision_mismatches, 0);
  EXPECT_GT(m.episodes_with_a_kick, m.episodes / 5)
      << m.episodes_with_a_kick << " of " << m.episodes << " episodes saw the opponent kick";
  // Traces round positions to 0.01 cm.
  EXPECT_GE(m.min_centre_distance_cm, wp.robots_contact_distance_cm() - 0.015)
      << "closest centre distance " << m.min_centre_distance_cm << " cm";
  EXPECT_EQ(m.fast_ball_leg_failures, 0)
      << m.fast_ball_leg_failures << " of " << m.kick_failures
      << " kick failures were a ball arriving faster than our fastest push into our legs";
  EXPECT_EQ(m.blocked_looks_counted_blind, 0)
      << m.blocked_looks_counted_blind << " of " << m.blocked_looks
      << " blocked looks were counted as blind";
  std::cout << who << ": " << m.episodes << " episodes, " << m.episodes_with_a_kick
            << " with the opponent's (one) kick, closest centres " << m.min_centre_distance_cm
            << " cm, " << m.opponent_ball_hits << " hits of our body by the opponent's ball, "
            << m.kick_failures << " kick failures (" << m.slow_opponent_ball_failures
            << " our robot walking into its slowed ball), " << m.blocked_looks << " blocked looks, "
            << m.saved_from_blind_rule << " episodes the old rule would have ended as lost, "
            << m.lost_balls << " lost balls\n";
}

TEST(OpponentEpisodes, AlwaysBallSeesOneKickSolidBodiesNoFalseKickFailuresNoBlockedBlindLooks) {
  auto policy = make_always_policy(SensingAction::kLookAtBall);
  const Measured m = run(*policy, 1401, 150);
  expect_the_papers_opponent(m, "always-ball");
  // The always-ball strategy does look through the opponent sometimes, or the rule went untested.
  EXPECT_GT(m.blocked_looks, 0) << "no blocked look in " << m.episodes << " episodes";
  EXPECT_GT(m.opponent_ball_hits, 0) << "the opponent's ball never met our body";
}

TEST(OpponentEpisodes, PointingSeesTheSameRules) {
  ThresholdParams t;
  auto policy = make_pointing_policy(t);
  const Measured m = run(*policy, 1402, 150);
  expect_the_papers_opponent(m, "pointing");
}

TEST(OpponentEpisodes, BlindLookRuleSparesABlockedLook) {
  EXPECT_TRUE(is_blind_ball_look(SensingAction::kLookAtBall, false, false, false));
  EXPECT_FALSE(is_blind_ball_look(SensingAction::kLookAtBall, false, true, false));
  EXPECT_FALSE(is_blind_ball_look(SensingAction::kLookAtBall, true, false, false));
  EXPECT_FALSE(is_blind_ball_look(SensingAction::kLookAtBall, false, false, true));
  EXPECT_FALSE(is_blind_ball_look(SensingAction::kLookAtTargetGoal, false, false, false));
}

}  // namespace
}  // namespace activesense

namespace activesense {
namespace {

// Bad input for the opponent's configuration: the retired cooldown (ignored), a body too large to
// place, an out-of-range radius.
TEST(OpponentConfig, IgnoresTheRetiredCooldownAndRefusesBodiesThatCannotBePlaced) {
  // The retired cooldown is read and ignored: every configuration stored before it was retired
  // (the API's database, a learner's store) holds it. It is not written back.
  const auto cooldown = config_from_json(
      nlohmann::json::parse(R"({"opponent": true, "world": {"opponent_kick_cooldown_s": 1.0}})"));
  ASSERT_TRUE(cooldown) << cooldown.error();
  EXPECT_FALSE(config_to_json(cooldown.value())["world"].contains("opponent_kick_cooldown_s"));
  EXPECT_FALSE(
      config_from_json(nlohmann::json::parse(R"({"world": {"opponent_kick_cooldown": 1}})")));
  const auto huge = config_from_json(
      nlohmann::json::parse(R"({"opponent": true, "world": {"opponent_body_radius_cm": 150}})"));
  ASSERT_FALSE(huge);
  EXPECT_NE(huge.error().find("opponent_body_radius_cm"), std::string::npos) << huge.error();
  // Without the opponent the same body radius places nothing and is accepted.
  EXPECT_TRUE(config_from_json(
      nlohmann::json::parse(R"({"opponent": false, "world": {"opponent_body_radius_cm": 150}})")));
  const auto negative = config_from_json(
      nlohmann::json::parse(R"({"opponent": true, "world": {"opponent_body_radius_cm": -1}})"));
  ASSERT_FALSE(negative);
  EXPECT_NE(negative.error().find("opponent_body_radius_cm"), std::string::npos)
      << negative.error();
}

}  // namespace
}  // namespace activesense
