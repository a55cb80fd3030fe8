// Configuration: defaults are the spec's, values round-trip, bad input gives a message naming the
// field.
#include <gtest/gtest.h>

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

}  // namespace
}  // namespace activesense
