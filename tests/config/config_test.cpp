// Configuration: defaults are the spec's, values round-trip, bad input gives a message naming the
// field.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "config/experiment_config.hpp"

namespace activesense {
namespace {

TEST(Config, DefaultsAreThePapersAndRoundTrip) {
  auto c = config_from_json(nlohmann::json::object());
  ASSERT_TRUE(c) << c.error();
  EXPECT_EQ(c->training.episodes_per_batch, 50);
  EXPECT_DOUBLE_EQ(c->training.gamma, 0.9);
  EXPECT_DOUBLE_EQ(c->training.tolerance, 0.01);
  EXPECT_EQ(c->episode.filter.particle_count, 200);
  EXPECT_DOUBLE_EQ(c->episode.world.field_length_cm, 440.0);
  auto j = config_to_json(c.value());
  j["world"]["ball_deceleration_cm_s2"] = 35.5;
  j["filter"]["particle_count"] = 120;
  auto back = config_from_json(j);
  ASSERT_TRUE(back) << back.error();
  EXPECT_DOUBLE_EQ(back->episode.world.ball_deceleration_cm_s2, 35.5);
  EXPECT_EQ(back->episode.filter.particle_count, 120);
  EXPECT_EQ(config_to_json(back.value()), j);
}

TEST(Config, BadValuesNameTheFieldAndTheRange) {
  auto r = config_from_json(nlohmann::json::parse(R"({"training": {"episodes_per_batch": 0}})"));
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error(), "training.episodes_per_batch must be between 1 and 1000000, got 0");
  r = config_from_json(nlohmann::json::parse(R"({"world": {"no_such_thing": 1}})"));
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error(), "unknown configuration key world.no_such_thing");
  r = config_from_json(nlohmann::json::parse(R"({"filter": {"particle_count": 10.5}})"));
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().find("whole number"), std::string::npos);
  r = config_from_json(nlohmann::json::parse(R"({"world": {"camera_hfov_rad": "wide"}})"));
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error(), "world.camera_hfov_rad must be a number");
  EXPECT_FALSE(config_from_json(nlohmann::json::parse(R"({"seed": -1})")));
  EXPECT_FALSE(config_from_json(nlohmann::json::parse(R"({"bogus": 1})")));
}

TEST(Config, TheKickedModeCannotBeMadeAbsorbingOrPriorless) {
  // An exit rate of 0 would let the kicked mode absorb every particle's ball, a velocity prior of 0
  // would make it the rolling mode again; a kick rate of 0 is the way to turn it off.
  auto r = config_from_json(
      nlohmann::json::parse(R"({"filter": {"ball_kicked_mode_exit_rate_per_s": 0}})"));
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error(),
            "filter.ball_kicked_mode_exit_rate_per_s must be between 0.001 and 1000, got 0");
  r = config_from_json(nlohmann::json::parse(R"({"filter": {"ball_kick_velocity_sd_cm_s": 0}})"));
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error(), "filter.ball_kick_velocity_sd_cm_s must be between 1 and 10000, got 0");
  EXPECT_FALSE(config_from_json(
      nlohmann::json::parse(R"({"filter": {"ball_kick_possible_within_cm": -1}})")));
  EXPECT_FALSE(
      config_from_json(nlohmann::json::parse(R"({"filter": {"ball_kick_rate_per_s": 1e9}})")));
  EXPECT_TRUE(
      config_from_json(nlohmann::json::parse(R"({"filter": {"ball_kick_rate_per_s": 0}})")));
}

// The at-rest mode's rates: a push rate near 0 would make the mode a trap (a ball come to rest
// could leave it only by a kick; the floor, 0.05 /s, is the push test's, BallModes in
// tests/estimation/filter_test.cpp); a stop rate of 0 is allowed (only balls first seen at rest
// enter it).
// Negative, huge, text and null are refused like every rate.
TEST(Config, TheAtRestModeCannotBeMadeATrap) {
  auto r =
      config_from_json(nlohmann::json::parse(R"({"filter": {"ball_rest_push_rate_per_s": 0}})"));
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error(), "filter.ball_rest_push_rate_per_s must be between 0.05 and 1000, got 0");
  EXPECT_FALSE(config_from_json(
      nlohmann::json::parse(R"({"filter": {"ball_rest_push_rate_per_s": 0.01}})")));
  EXPECT_TRUE(config_from_json(
      nlohmann::json::parse(R"({"filter": {"ball_rest_push_rate_per_s": 0.05}})")));
  r = config_from_json(
      nlohmann::json::parse(R"({"filter": {"ball_rolling_stop_rate_per_s": -1}})"));
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error(), "filter.ball_rolling_stop_rate_per_s must be between 0 and 1000, got -1");
  for (const char* bad : {R"({"filter": {"ball_rest_push_rate_per_s": 1e9}})",
                          R"({"filter": {"ball_rolling_stop_rate_per_s": "fast"}})",
                          R"({"filter": {"ball_rolling_stop_rate_per_s": null}})"})
    EXPECT_FALSE(config_from_json(nlohmann::json::parse(bad))) << bad;
  EXPECT_TRUE(config_from_json(
      nlohmann::json::parse(R"({"filter": {"ball_rolling_stop_rate_per_s": 0}})")));
}

Result<ExperimentConfig> parse(const char* text) {
  return config_from_json(nlohmann::json::parse(text));
}

bool mentions(const std::string& message, const std::string& what) {
  return message.find(what) != std::string::npos;
}

TEST(ConfigChecks, AFarBallStartIsRefusedWithTheLargestThatFits) {
  // This configuration once made every start placement loop for ever.
  const auto r = parse(R"({"world": {"ball_start_min_robot_distance_cm": 500}})");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.kind(), ErrorKind::kInvalidArgument);
  EXPECT_TRUE(r.error().rfind("world.ball_start_min_robot_distance_cm (500) must be at most ", 0) ==
              0)
      << r.error();
  EXPECT_TRUE(mentions(r.error(), "world.ball_start_min_wall_distance_cm 20")) << r.error();
  // The largest value it names is accepted, one more is not.
  const std::string text = r.error().substr(r.error().find("at most ") + 8);
  const int largest = std::stoi(text);
  ExperimentConfig c;
  c.episode.world.ball_start_min_robot_distance_cm = largest;
  EXPECT_TRUE(validate_config(c)) << largest;
  c.episode.world.ball_start_min_robot_distance_cm = largest + 1;
  EXPECT_FALSE(validate_config(c)) << largest;
}

TEST(ConfigChecks, EveryMinimumMustBeBelowItsMaximum) {
  const std::vector<std::pair<const char*, const char*>> cases = {
      {R"({"world": {"min_range_cm": 700}})",
       "world.min_range_cm (700) must be below world.max_range_cm (600)"},
      {R"({"world": {"marker_band_low_cm": 45}})",
       "world.marker_band_low_cm (45) must be below world.marker_band_high_cm (40)"},
      {R"({"world": {"marker_band_high_cm": 60}})",
       "world.marker_band_high_cm (60) must be at most world.marker_height_cm (40)"},
      {R"({"world": {"false_positive_max_range_cm": 2}})",
       "world.min_range_cm (5) must be at most world.false_positive_max_range_cm (2)"},
      {R"({"world": {"ball_detection_probability_min": 0.99}})",
       "world.ball_detection_probability_min (0.99) must be at most "
       "world.ball_detection_probability_at_0m (0.95)"},
      {R"({"world": {"goal_width_cm": 300}})",
       "world.goal_width_cm (300) must be below world.field_width_cm (290)"},
      {R"({"control": {"dock_fix_within_cm": 200}})",
       "control.dock_fix_within_cm (200) must be at most control.dock_release_beyond_cm (100)"},
  };
  for (const auto& [text, message] : cases) {
    const auto r = parse(text);
    ASSERT_FALSE(r) << text;
    EXPECT_EQ(r.error(), message);
  }
}

TEST(ConfigChecks, StartRegionsMustFitOnTheField) {
  auto r = parse(R"({"world": {"start_min_wall_distance_cm": 150}})");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error(),
            "world.start_min_wall_distance_cm (150) must be below half of world.field_width_cm "
            "(290): no room is left to place the robot");
  r = parse(R"({"world": {"ball_start_min_wall_distance_cm": 145}})");
  ASSERT_FALSE(r);
  EXPECT_TRUE(mentions(r.error(), "world.ball_start_min_wall_distance_cm (145)")) << r.error();
  // The opponent needs room too: a body this long leaves it almost none.
  EXPECT_TRUE(parse(R"({"world": {"body_length_cm": 200}})"));
  r = parse(R"({"opponent": true, "world": {"body_length_cm": 200}})");
  ASSERT_FALSE(r);
  EXPECT_TRUE(mentions(r.error(), "with the opponent")) << r.error();
  EXPECT_TRUE(mentions(r.error(), "world.body_length_cm (200)")) << r.error();
  // An opponent body that holds the ball beyond its reach would never kick (found in review:
  // 12 + 4.2 <= 14 + 6 holds by default; 15.8 is the largest radius that kicks).
  EXPECT_TRUE(parse(R"({"opponent": true, "world": {"opponent_body_radius_cm": 15.8}})"));
  EXPECT_TRUE(parse(R"({"world": {"opponent_body_radius_cm": 16}})"));
  r = parse(R"({"opponent": true, "world": {"opponent_body_radius_cm": 16}})");
  ASSERT_FALSE(r);
  EXPECT_TRUE(mentions(r.error(), "world.opponent_body_radius_cm (16)")) << r.error();
  EXPECT_TRUE(mentions(r.error(), "never kick")) << r.error();
}

// The filter's kick bound must cover the world's kick reach (14 + 6 + 20/30 = 20.7 cm by
// default, the bound 21): widening the opponent's reach or nose, or narrowing the bound, is
// refused with the opponent playing and accepted without it or with kicks off.
TEST(ConfigChecks, TheKickBoundMustCoverTheOpponentsReach) {
  EXPECT_TRUE(parse(R"({"opponent": true})"));
  EXPECT_TRUE(parse(R"({"world": {"opponent_reach_cm": 10}})"));
  auto r = parse(R"({"opponent": true, "world": {"opponent_reach_cm": 10}})");
  ASSERT_FALSE(r);
  EXPECT_EQ(
      r.error(),
      "with the opponent, filter.ball_kick_possible_within_cm (21) must be at least "
      "world.grab_window_ahead_cm (14) plus world.opponent_reach_cm (10) plus a frame of "
      "world.opponent_speed_cm_s (20), 24.6666666666667: the filter would rule out kicks from "
      "where the opponent kicks");
  r = parse(R"({"opponent": true, "world": {"grab_window_ahead_cm": 15}})");
  ASSERT_FALSE(r);
  EXPECT_TRUE(mentions(r.error(), "world.grab_window_ahead_cm (15)")) << r.error();
  r = parse(R"({"opponent": true, "filter": {"ball_kick_possible_within_cm": 20.5}})");
  ASSERT_FALSE(r);
  EXPECT_TRUE(mentions(r.error(), "filter.ball_kick_possible_within_cm (20.5)")) << r.error();
  EXPECT_TRUE(parse(R"({"opponent": true, "world": {"opponent_reach_cm": 10},
                        "filter": {"ball_kick_possible_within_cm": 25}})"));
  EXPECT_TRUE(parse(R"({"opponent": true, "world": {"opponent_reach_cm": 10},
                        "filter": {"ball_kick_rate_per_s": 0}})"));
}

TEST(ConfigChecks, SizesAreBoundedByTheMemoryTheyNeed) {
  const auto r = parse(R"({"training": {"episodes_per_batch": 1000000, "max_batches": 100}})");
  ASSERT_FALSE(r);
  EXPECT_TRUE(r.error().rfind("training.episodes_per_batch (1000000) x training.max_batches (100) "
                              "x 181 transitions per episode",
                              0) == 0)
      << r.error();
  EXPECT_TRUE(mentions(r.error(), "TiB of samples, more than the 8 GiB")) << r.error();
  // Longer episodes count: one decision per frame for an hour at 1000 Hz.
  const auto longer = parse(
      R"({"episode": {"time_limit_s": 3600, "frames_per_decision": 1}, "world": {"frame_rate_hz": 1000}})");
  ASSERT_FALSE(longer);
  EXPECT_TRUE(mentions(longer.error(), "3600001 transitions per episode")) << longer.error();
  // The defaults are far inside the budget; so is the evaluation's default size.
  ExperimentConfig c;
  EXPECT_TRUE(validate_config(c));
  EXPECT_TRUE(check_episode_memory(c, 1000, "--episodes"));
  const Status s = check_episode_memory(c, 10'000'000, "--episodes");
  ASSERT_FALSE(s);
  EXPECT_TRUE(s.error().rfind("--episodes (10000000) x 181 transitions per episode", 0) == 0)
      << s.error();
}

TEST(ConfigChecks, NumbersMustBeFiniteAndTypesRight) {
  nlohmann::json j;
  j["world"]["field_length_cm"] = std::nan("");
  auto r = config_from_json(j);
  ASSERT_FALSE(r);
  EXPECT_TRUE(mentions(r.error(), "world.field_length_cm must be between")) << r.error();
  j["world"]["field_length_cm"] = INFINITY;
  EXPECT_FALSE(config_from_json(j));
  r = parse(R"({"name": 5})");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error(), "name must be a non-empty string");
  r = parse(R"({"world": [1, 2]})");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error(), "world must be an object");
  r = parse(R"({"seed": 1.5})");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error(), "seed must be a non-negative integer");
  r = parse(R"({"opponent": "yes"})");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error(), "opponent must be true or false");
}

TEST(ConfigChecks, OverridesAreCheckedAgain) {
  ExperimentConfig c;
  c.training.max_batches = 100000;  // what `train --batches 100000` sets
  const Status s = validate_config(c);
  ASSERT_FALSE(s);
  EXPECT_TRUE(mentions(s.error(), "training.max_batches (100000)")) << s.error();
}

TEST(ConfigFiles, EveryBadFileIsAnErrorNamingThePath) {
  const std::string dir = testing::TempDir();
  const auto write = [&](const std::string& name, const std::string& text) {
    const std::string path = dir + "/" + name;
    std::ofstream(path, std::ios::binary) << text;
    return path;
  };
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"/nonexistent/config.json", "cannot open configuration file /nonexistent/config.json"},
      {dir, "configuration file " + dir + " is a directory, not a file"},
      {write("empty.json", ""), "is empty"},
      {write("truncated.json", R"({"world": {"field_len)"), "is not valid JSON: parse error"},
      {write("garbage.json", std::string("\x7f\x45\x4c\x46\x02\x01\x00\xff", 8)),
       "is not valid JSON"},
      {write("overflow.json", R"({"world": {"field_length_cm": 1e999}})"), "number overflow"},
      {write("far.json", R"({"world": {"ball_start_min_robot_distance_cm": 500}})"),
       "far.json: world.ball_start_min_robot_distance_cm (500) must be at most"},
  };
  for (const auto& [path, message] : cases) {
    const auto r = read_config_file(path);
    ASSERT_FALSE(r) << path;
    EXPECT_TRUE(mentions(r.error(), message)) << path << ": " << r.error();
    for (char ch : r.error()) EXPECT_TRUE(ch >= 0x20 && ch < 0x7f) << r.error();
  }
}

TEST(ConfigEvaluation, DefaultsAreScriptsRunsAndRoundTrip) {
  auto c = parse("{}");
  ASSERT_TRUE(c) << c.error();
  const EvaluationParams& e = c->evaluation;
  EXPECT_TRUE(e.enabled);
  EXPECT_EQ(e.tuning_seed, 1001u);
  EXPECT_EQ(e.tuning_episodes, 300);
  EXPECT_EQ(e.evaluation_seed, 2001u);
  EXPECT_EQ(e.evaluation_episodes, 1000);
  EXPECT_EQ(e.baselines, (std::vector<std::string>{"pointing", "panning", "greedy"}));
  EXPECT_EQ(e.also, (std::vector<std::string>{"ball"}));
  EXPECT_TRUE(e.tuning_values.empty());
  auto set = parse(R"({"evaluation": {"enabled": false, "tuning_seed": 7, "tuning_episodes": 3,
      "evaluation_seed": 18446744073709551615, "evaluation_episodes": 4, "baselines": ["panning"],
      "also": ["random", "always-ball", "pointing"], "tuning_values": [0.5, 2]}})");
  ASSERT_TRUE(set) << set.error();
  EXPECT_FALSE(set->evaluation.enabled);
  EXPECT_EQ(set->evaluation.evaluation_seed, UINT64_MAX);
  EXPECT_EQ(set->evaluation.also.size(), 3u);
  EXPECT_EQ(set->evaluation.tuning_values, (std::vector<double>{0.5, 2.0}));
  const auto j = config_to_json(set.value());
  auto back = config_from_json(j);
  ASSERT_TRUE(back) << back.error();
  EXPECT_EQ(config_to_json(back.value()), j);
  EXPECT_EQ(j["evaluation"]["baselines"], nlohmann::json::parse(R"(["panning"])"));
  // Empty lists are allowed: nothing tuned, or nothing but the learned policy evaluated.
  EXPECT_TRUE(parse(R"({"evaluation": {"baselines": [], "also": []}})"));
}

TEST(ConfigEvaluation, BadValuesNameTheField) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {R"({"evaluation": 1})", "evaluation must be an object"},
      {R"({"evaluation": {"enabled": 1}})", "evaluation.enabled must be true or false"},
      {R"({"evaluation": {"tuning_seed": -1}})",
       "evaluation.tuning_seed must be a non-negative integer"},
      {R"({"evaluation": {"evaluation_seed": 1.5}})",
       "evaluation.evaluation_seed must be a non-negative integer"},
      {R"({"evaluation": {"tuning_episodes": 0}})",
       "evaluation.tuning_episodes must be a whole number between 1 and 1000000, got 0"},
      {R"({"evaluation": {"evaluation_episodes": 1e12}})",
       "evaluation.evaluation_episodes must be a whole number between 1 and 1000000, got "
       "1000000000000"},
      {R"({"evaluation": {"evaluation_episodes": 2.5}})",
       "evaluation.evaluation_episodes must be a whole number between 1 and 1000000, got 2.5"},
      {R"({"evaluation": {"tuning_episodes": "300"}})",
       "evaluation.tuning_episodes must be a whole number between 1 and 1000000"},
      {R"({"evaluation": {"baselines": "pointing"}})",
       "evaluation.baselines must be an array of strategy names"},
      {R"({"evaluation": {"baselines": ["ball"]}})",
       "evaluation.baselines must hold pointing, panning or greedy, got 'ball'"},
      {R"({"evaluation": {"baselines": ["pointing", "pointing"]}})",
       "evaluation.baselines names 'pointing' twice"},
      {R"({"evaluation": {"also": [3]}})", "evaluation.also must hold strings"},
      {R"({"evaluation": {"also": ["../../etc/passwd.json"]}})",
       "evaluation.also must hold random, ball, always-ACTION, pointing, panning or greedy, got "
       "'../../etc/passwd.json'"},
      {R"({"evaluation": {"also": ["always-sideways"]}})", "got 'always-sideways'"},
      {R"({"evaluation": {"also": ["learned"]}})", "got 'learned'"},
      {R"({"evaluation": {"also": ["pointing"]}})",
       "evaluation.also names 'pointing', which evaluation.baselines already tunes and evaluates"},
      {R"({"evaluation": {"tuning_values": 0.5}})",
       "evaluation.tuning_values must be an array of numbers"},
      {R"({"evaluation": {"tuning_values": [-1]}})",
       "evaluation.tuning_values must hold numbers between 0 and 100, got -1"},
      {R"({"evaluation": {"tuning_values": [null]}})",
       "evaluation.tuning_values must hold numbers between 0 and 100"},
      {R"({"evaluation": {"tuning_values": [1e999]}})", "number overflow"},
      {R"({"evaluation": {"tuning_episodes": 1e999}})", "number overflow"},
      {R"({"evaluation": {"bogus": true}})", "unknown configuration key evaluation.bogus"},
  };
  for (const auto& [text, message] : cases) {
    const auto j = nlohmann::json::parse(text, nullptr, false);
    if (j.is_discarded()) {  // an overflowing number is refused by the parser already
      EXPECT_EQ(message, "number overflow") << text;
      continue;
    }
    const auto r = config_from_json(j);
    ASSERT_FALSE(r) << text;
    EXPECT_TRUE(mentions(r.error(), message)) << text << ": " << r.error();
  }
  // A very long name is cut in the message, not echoed whole.
  const std::string long_name(100000, 'x');
  const auto r = config_from_json({{"evaluation", {{"also", {long_name}}}}});
  ASSERT_FALSE(r);
  EXPECT_LT(r.error().size(), 300u);
  nlohmann::json many = nlohmann::json::array();
  for (int i = 0; i < 101; ++i) many.push_back(1.0);
  const auto m = config_from_json({{"evaluation", {{"tuning_values", many}}}});
  ASSERT_FALSE(m);
  EXPECT_EQ(m.error(), "evaluation.tuning_values may hold at most 100 values, got 101");
}

}  // namespace
}  // namespace activesense
