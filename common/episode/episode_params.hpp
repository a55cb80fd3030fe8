// What configures one episode: the reward and episode parameters (with for_each tables of JSON
// names and ranges) and EpisodeConfig, which gathers them with the world's, the filter's and the
// controllers' parameters. Header-only, so the configuration room holds an episode's configuration
// without linking the simulator, the filter or the controllers.
#pragma once

#include <optional>

#include "control/control_params.hpp"
#include "estimation/filter_params.hpp"
#include "sim/params.hpp"
#include "sim/start_placement.hpp"

namespace activesense {

struct RewardParams {
  double goal = 4.0;
  double miss_at_post = 1.5;
  double miss_far = 0.1;
  double miss_far_distance_cm = 50.0;
  double kick_failure = -5.0;
  double lost_ball = -5.0;
  double time_limit = -5.0;
  double step_cost = -0.05;
};

template <class P, class F>
void for_each_reward_param(P& p, F&& f) {
  f("goal", p.goal, -1000.0, 1000.0);
  f("miss_at_post", p.miss_at_post, -1000.0, 1000.0);
  f("miss_far", p.miss_far, -1000.0, 1000.0);
  f("miss_far_distance_cm", p.miss_far_distance_cm, 0.001, 10000.0);
  f("kick_failure", p.kick_failure, -1000.0, 1000.0);
  f("lost_ball", p.lost_ball, -1000.0, 1000.0);
  f("time_limit", p.time_limit, -1000.0, 1000.0);
  f("step_cost", p.step_cost, -1000.0, 1000.0);
}

struct EpisodeParams {
  double time_limit_s = 90.0;
  int frames_per_decision = 15;
  double lost_ball_after_s = 4.0;
  int lost_ball_after_blind_looks = 3;
  double opponent_distance_cap_cm = 300.0;
};

template <class P, class F>
void for_each_episode_param(P& p, F&& f) {
  f("time_limit_s", p.time_limit_s, 1.0, 3600.0);
  f("frames_per_decision", p.frames_per_decision, 1, 1000);
  f("lost_ball_after_s", p.lost_ball_after_s, 0.1, 3600.0);
  f("lost_ball_after_blind_looks", p.lost_ball_after_blind_looks, 1, 1000);
  f("opponent_distance_cap_cm", p.opponent_distance_cap_cm, 1.0, 10000.0);
}

struct EpisodeConfig {
  WorldParams world;
  FilterParams filter;
  ControlParams control;
  RewardParams reward;
  EpisodeParams episode;
  bool opponent = false;
  std::optional<StartPlacement> placement;  // robot and ball placed by hand instead of drawn
};

}  // namespace activesense
