// The basis (324 and 486 features, the two tilings), greedy ties, the baselines' choices and the
// policy file round trip and its rejections.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <functional>
#include <set>

#include "policy/basis.hpp"
#include "policy/decision.hpp"
#include "policy/policy_file.hpp"
#include "policy/sensing_policy.hpp"
#include "policy/state_json.hpp"

namespace activesense {
namespace {

AugmentedState state_at(double d_cm) {
  AugmentedState s;
  s.ball_distance_cm = d_cm;
  s.ball_bearing_rad = -0.5;
  s.robot_entropy = 2.0;
  s.ball_entropy = 8.0;
  s.goal_bearing_entropy = 1.5;
  s.pan_rad = 0.2;
  for (int a = 0; a < kSensingActionCount; ++a) s.target_pan_rad[a] = -1.2 + 0.3 * a;
  return s;
}

TEST(Basis, HasThePapersFeatureCounts) {
  EXPECT_EQ(Basis{}.size(), 324);
  Basis o;
  o.opponent = true;
  EXPECT_EQ(o.size(), 486);
}

TEST(Basis, EntropySquaresComeAfterThePapersSixAndBeforeTheOpponents) {
  Basis sq;
  sq.entropy_squares = true;
  EXPECT_EQ(sq.size(), 9 * 6 * 9);
  Basis both = sq;
  both.opponent = true;
  EXPECT_EQ(both.size(), 9 * 6 * 12);
  ASSERT_EQ(both.feature_names().size(), 12u);
  EXPECT_EQ(both.feature_names()[7], "ball_entropy_squared");
  EXPECT_EQ(both.feature_names()[9], "ball_speed");
  EXPECT_NE(sq.id(), Basis{}.id());
  AugmentedState s = state_at(100);
  s.ball_speed_cm_s = 50.0;
  int idx[kMaxActiveFeatures], idx0[kMaxActiveFeatures];
  double val[kMaxActiveFeatures], val0[kMaxActiveFeatures];
  Basis paper_opponent;
  paper_opponent.opponent = true;
  const int n = both.features(s, SensingAction::kLookAtBall, idx, val);
  const int n0 = paper_opponent.features(s, SensingAction::kLookAtBall, idx0, val0);
  ASSERT_EQ(n, 12);
  ASSERT_EQ(n0, 9);
  for (int j = 0; j < 6; ++j) EXPECT_DOUBLE_EQ(val[j], val0[j]);  // the paper's six, unchanged
  EXPECT_DOUBLE_EQ(val[7], val0[2] * val0[2]);                    // (scaled H_b)²
  for (int j = 0; j < 3; ++j) EXPECT_DOUBLE_EQ(val[9 + j], val0[6 + j]);
}

TEST(Basis, TwoOffsetTilingsGiveOneOrTwoActiveIntervals) {
  const Basis b;
  int idx[kMaxActiveFeatures];
  double val[kMaxActiveFeatures];
  // 22 cm: tiling one says interval 1 (20-30), tiling two interval 0 (< 25): two blocks, 1/2 each.
  int n = b.features(state_at(22), SensingAction::kLookAtMarker2, idx, val);
  ASSERT_EQ(n, 12);
  EXPECT_EQ(idx[0], (3 * 6 + 0) * 6);
  EXPECT_EQ(idx[6], (3 * 6 + 1) * 6);
  EXPECT_DOUBLE_EQ(val[5], 0.5);
  EXPECT_DOUBLE_EQ(val[11], 0.5);
  // 10 cm and 100 cm: both tilings agree (first and last interval): one block with weight 1.
  n = b.features(state_at(10), SensingAction::kLookAtBall, idx, val);
  ASSERT_EQ(n, 6);
  EXPECT_DOUBLE_EQ(val[5], 1.0);
  n = b.features(state_at(100), SensingAction::kLookAtOwnGoal, idx, val);
  ASSERT_EQ(n, 6);
  EXPECT_EQ(idx[0], (8 * 6 + 5) * 6);
  // |θ_n| is the pan distance of the action.
  EXPECT_DOUBLE_EQ(val[4], std::abs(state_at(100).target_pan_rad[8] - 0.2) * b.pan_distance_scale);
}

TEST(Basis, EveryFeatureIsReachable) {
  Basis b;
  b.opponent = true;
  std::set<int> seen;
  int idx[kMaxActiveFeatures];
  double val[kMaxActiveFeatures];
  for (double d = 0; d < 100; d += 1)
    for (int a = 0; a < kSensingActionCount; ++a) {
      const int n = b.features(state_at(d), action_at(a), idx, val);
      seen.insert(idx, idx + n);
    }
  EXPECT_EQ(static_cast<int>(seen.size()), b.size());
  EXPECT_EQ(*seen.rbegin(), b.size() - 1);
}

TEST(LinearPolicy, GreedyTiesGoToTheLowestAction) {
  const Basis b;
  std::vector<double> w(b.size(), 0.0);
  EXPECT_EQ(greedy_action(b, w, state_at(50)), SensingAction::kLookAtBall);
  // Make marker3 and target_goal equally best.
  for (int k = 0; k < 6; ++k) w[(4 * 6 + k) * 6 + 5] = w[(7 * 6 + k) * 6 + 5] = 1.0;
  EXPECT_EQ(greedy_action(b, w, state_at(50)), SensingAction::kLookAtMarker3);
}

TEST(Baselines, LookAtTheBallWhenNearOrCertain) {
  ThresholdParams t;
  t.goal_bearing_entropy_threshold = 1.0;
  Rng rng(1);
  for (auto make : {make_panning_policy, make_pointing_policy}) {
    auto p = make(t);
    p->begin_episode();
    AugmentedState s = state_at(25);  // within 30 cm
    EXPECT_EQ(p->choose(s, rng), SensingAction::kLookAtBall);
    s = state_at(100);
    s.goal_bearing_entropy = 0.5;  // below threshold
    EXPECT_EQ(p->choose(s, rng), SensingAction::kLookAtBall);
    s.goal_bearing_entropy = 2.0;
    EXPECT_NE(p->choose(s, rng), SensingAction::kLookAtBall);
  }
}

TEST(Baselines, PointingAlternatesBetweenTheTwoClosestLandmarks) {
  auto p = make_pointing_policy(ThresholdParams{0.5});
  Rng rng(1);
  AugmentedState s = state_at(100);
  for (int a = 0; a < kSensingActionCount; ++a) s.target_pan_rad[a] = 1.0;
  s.target_pan_rad[5] = 0.1;
  s.target_pan_rad[2] = -0.2;
  EXPECT_EQ(p->choose(s, rng), SensingAction::kLookAtMarker4);
  EXPECT_EQ(p->choose(s, rng), SensingAction::kLookAtMarker1);
  EXPECT_EQ(p->choose(s, rng), SensingAction::kLookAtMarker4);
}

TEST(Baselines, PanningSweepsEveryLandmarkInPanRangeOnce) {
  ThresholdParams t{0.5};
  auto p = make_panning_policy(t);
  Rng rng(1);
  AugmentedState s = state_at(100);
  s.pan_rad = -1.0;
  std::vector<int> order;
  for (int i = 0; i < 8; ++i) {
    const auto a = p->choose(s, rng);
    if (a == SensingAction::kLookAtBall) break;
    order.push_back(index_of(a));
  }
  // Target pans -1.2 + 0.3a: landmarks 1..8 at -0.9 .. 1.2, all within ±88°; from the left side.
  ASSERT_EQ(order.size(), 8u);
  for (std::size_t i = 0; i < order.size(); ++i) EXPECT_EQ(order[i], static_cast<int>(i) + 1);
}

TEST(PolicyFile, RoundTripsAndActsIdentically) {
  for (const bool squares : {false, true}) {
    PolicyFile f;
    f.policy.basis.entropy_squares = squares;
    f.experiment = "exp-1";
    f.policy_version = 7;
    Rng rng(4);
    for (int i = 0; i < f.policy.basis.size(); ++i) f.policy.weights.push_back(rng.normal());
    auto back = policy_from_json(nlohmann::json::parse(policy_to_json(f).dump()));
    ASSERT_TRUE(back) << back.error();
    EXPECT_EQ(back->experiment, "exp-1");
    EXPECT_EQ(back->policy_version, 7);
    EXPECT_EQ(back->policy.weights, f.policy.weights);
    for (double d : {5.0, 27.0, 44.0, 90.0})
      EXPECT_EQ(greedy_action(f.policy.basis, f.policy.weights, state_at(d)),
                greedy_action(back->policy.basis, back->policy.weights, state_at(d)));
    EXPECT_EQ(back->policy.basis.id(), f.policy.basis.id());
  }
}

TEST(PolicyFile, RejectsWrongSizesVersionsAndGarbage) {
  PolicyFile f;
  f.policy.weights.assign(f.policy.basis.size(), 0.0);
  nlohmann::json j = policy_to_json(f);
  j["weights"].push_back(1.0);
  auto r = policy_from_json(j);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().find("325 weights"), std::string::npos) << r.error();
  j = policy_to_json(f);
  j["format_version"] = 99;
  EXPECT_FALSE(policy_from_json(j));
  EXPECT_FALSE(policy_from_json(nlohmann::json::parse("[1,2]")));
  j = policy_to_json(f);
  j["basis"].erase("scales");
  EXPECT_FALSE(policy_from_json(j));
}

TEST(PolicyFile, EveryBadFieldIsNamed) {
  PolicyFile f;
  f.policy.weights.assign(f.policy.basis.size(), 0.0);
  const nlohmann::json good = policy_to_json(f);
  ASSERT_TRUE(policy_from_json(good));
  const auto refused = [&](const std::function<void(nlohmann::json&)>& edit) {
    nlohmann::json j = good;
    edit(j);
    auto r = policy_from_json(j);
    return r ? std::string("accepted") : r.error();
  };
  EXPECT_EQ(refused([](auto& j) { j["experiment"] = 5; }), "experiment must be a string");
  // The two checks the README asks of every reader (a review found this one skipped them).
  EXPECT_EQ(refused([](auto& j) { j["basis"]["distance_intervals"] = 7; }),
            "basis.distance_intervals must be 6");
  EXPECT_EQ(refused([](auto& j) { j["basis"].erase("distance_intervals"); }),
            "basis.distance_intervals is missing");
  EXPECT_EQ(refused([](auto& j) { j["basis"]["size"] = 999; }),
            "basis.size must be 324 for basis kwok-fox-2004");
  EXPECT_EQ(refused([](auto& j) { j["basis"]["size"] = "324"; }),
            "basis.size must be 324 for basis kwok-fox-2004");
  EXPECT_EQ(refused([](auto& j) { j["policy_version"] = 1e300; }),
            "policy_version must be a whole number >= 0");
  EXPECT_EQ(refused([](auto& j) { j["policy_version"] = -1; }),
            "policy_version must be a whole number >= 0");
  EXPECT_EQ(refused([](auto& j) { j["format_version"] = "1"; }),
            "format_version must be a whole number");
  EXPECT_EQ(refused([](auto& j) { j["epsilon"] = "a little"; }), "epsilon must be a number");
  EXPECT_EQ(refused([](auto& j) { j["basis"]["scales"]["robot_entropy"] = "x"; }),
            "basis.scales.robot_entropy must be a number");
  EXPECT_EQ(refused([](auto& j) { j["basis"]["scales"].erase("ball_speed"); }),
            "basis.scales.ball_speed is missing");
  EXPECT_EQ(refused([](auto& j) { j["basis"]["tiling_weight"] = nullptr; }),
            "basis.tiling_weight must be a number");
  EXPECT_EQ(refused([](auto& j) {
              j["basis"]["tiling_one_edges_cm"] = {60, 50, 40, 30, 20};
            }),
            "basis.tiling_one_edges_cm must increase");
  EXPECT_EQ(refused([](auto& j) { j["basis"]["opponent"] = 1; }),
            "basis.opponent must be true or false");
  EXPECT_EQ(refused([](auto& j) { j["weights"][3] = "big"; }),
            "policy weights must be finite numbers");
  EXPECT_EQ(refused([](auto& j) { j["weights"][3] = std::nan(""); }),
            "policy weights must be finite numbers");
  EXPECT_EQ(refused([](auto& j) { j["actions"] = "ball"; }), "actions must name the 9 actions");
}

TEST(JsonFile, EveryWayAPathCanBeWrongIsAnError) {
  const std::string dir = testing::TempDir();
  const auto write = [&](const std::string& name, const std::string& text) {
    const std::string path = dir + "/" + name;
    std::ofstream(path, std::ios::binary) << text;
    return path;
  };
  EXPECT_EQ(read_json_file("/nonexistent/p.json", "policy").kind(), ErrorKind::kNotFound);
  const std::vector<std::pair<std::string, std::string>> cases = {
      {dir, "policy file " + dir + " is a directory, not a file"},
      {write("p-empty.json", "  \n"), "is empty"},
      {write("p-trunc.json", R"({"format": "activesense-po)"), "is not valid JSON"},
      {write("p-garbage.json", std::string("\x89PNG\r\n\x1a\n\0\0", 10)), "is not valid JSON"},
      {write("p-overflow.json", "[1e999]"), "number overflow"},
  };
  for (const auto& [path, message] : cases) {
    const auto r = read_policy_file(path);
    ASSERT_FALSE(r) << path;
    EXPECT_NE(r.error().find(message), std::string::npos) << r.error();
    for (char ch : r.error()) EXPECT_TRUE(ch >= 0x20 && ch < 0x7f) << r.error();
  }
  const auto ok = read_json_file(write("p-ok.json", R"({"a": [1, 2]})"), "test");
  ASSERT_TRUE(ok) << ok.error();
  EXPECT_EQ((*ok)["a"][1], 2);
}

TEST(Decision, IsTheGreedyActionAndTheBasisQValues) {
  Basis b;
  std::vector<double> w(b.size());
  for (int i = 0; i < b.size(); ++i) w[i] = std::cos(0.91 * i);
  for (double d : {10.0, 22.0, 37.5, 80.0}) {
    const AugmentedState s = state_at(d);
    const PolicyDecision decision = decide(b, w, s);
    EXPECT_EQ(decision.action, greedy_action(b, w, s));
    EXPECT_EQ(decision.q_values, b.q_values(s, w.data()));
    const auto j = decision_to_json(decision);
    EXPECT_EQ(j["action"], std::string(name_of(decision.action)));
    EXPECT_EQ(j["q"].get<std::vector<double>>(),
              std::vector<double>(decision.q_values.begin(), decision.q_values.end()));
  }
  // Ties go to the lowest action index.
  EXPECT_EQ(decide(b, std::vector<double>(b.size(), 0.0), state_at(30)).action,
            SensingAction::kLookAtBall);
}

TEST(Decision, AnOpponentBasisNeedsTheOpponentFields) {
  Basis opponent;
  opponent.opponent = true;
  auto j = state_to_json(state_at(40));
  EXPECT_TRUE(state_for_basis(opponent, j));
  EXPECT_TRUE(state_for_basis(Basis{}, j));
  j.erase("opponent_free_distance_cm");
  auto r = state_for_basis(opponent, j);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().find("missing \"opponent_free_distance_cm\""), std::string::npos)
      << r.error();
  EXPECT_TRUE(state_for_basis(Basis{}, j));  // without the opponent the fields are not used
}

}  // namespace
}  // namespace activesense
