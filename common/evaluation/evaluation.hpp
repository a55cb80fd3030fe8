// Comparing sensing strategies the way the paper does (section V): every strategy on the same
// episode seeds, under two protocols — many random starts, or the paper's real-robot protocol
// (3 robot starts × 5 ball positions within 2 m of the goal, 3 runs of 15 episodes) — with the
// Table 1 columns, confidence intervals and what the strategy looks at by distance to the ball.
// Also the threshold (and greedy weight) sweeps that tune the hand-made baselines.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "config/experiment_config.hpp"
#include "episode/batch.hpp"

namespace activesense {

// random | ball | panning | pointing | greedy | always-ACTION | PATH.json (a policy file).
Result<std::unique_ptr<SensingPolicy>> make_policy_from_spec(const std::string& spec,
                                                             const ExperimentConfig& config);

enum class Protocol { kRandomStarts, kRobot };
Result<Protocol> protocol_named(const std::string& name);

// The real-robot protocol's placements (robot starts and ball positions, our choice: the paper
// gives only "within 2 m of the goal").
std::vector<Pose> robot_protocol_robot_starts();
std::vector<Vec2> robot_protocol_ball_positions();
inline constexpr int kRobotProtocolRuns = 3;

// How often a strategy chose each action, by estimated ball distance.
inline constexpr std::array<double, 4> kProfileEdgesCm = {30.0, 60.0, 100.0, 200.0};
struct ActionProfile {
  std::array<std::array<long, kSensingActionCount>, kProfileEdgesCm.size() + 1> counts{};
  void add(const EpisodeResult& e);
};

struct Evaluation {
  std::string policy;
  Summary summary;
  ActionProfile profile;
};

// Runs `episodes` episodes (random starts) or the 45 of the robot protocol; fails as
// run_episodes does.
Result<Evaluation> evaluate(const EpisodeConfig& config, const SensingPolicy& policy,
                            const std::string& name, Protocol protocol, std::uint64_t seed,
                            int episodes, int threads,
                            const std::function<void(int, int)>& progress = {});

nlohmann::json evaluation_to_json(const Evaluation& e);

// One point of a baseline sweep and the whole sweep.
struct TunePoint {
  nlohmann::json params;  // the config section the point sets, e.g. {"pointing": {...}}
  Summary summary;
};
struct TuneResult {
  std::string strategy;
  std::vector<TunePoint> points;
  int best = -1;  // highest mean return (the first of equals)
  void add(TunePoint p);
};
// [{"params", "summary"}, ...] with each summary written by summary_json.
nlohmann::json tune_points_to_json(const TuneResult& r,
                                   nlohmann::json (*summary_json)(const Summary&));
// The candidates of a sweep: thresholds for panning and pointing (nats), weight triples for
// greedy. `values` overrides the thresholds (ignored for greedy).
Result<std::vector<nlohmann::json>> tune_candidates(const std::string& strategy,
                                                    const std::vector<double>& values);
// Applies a config fragment such as {"pointing": {"goal_bearing_entropy_threshold": 0.8}}.
Status apply_tuned(ExperimentConfig& config, const nlohmann::json& fragment);

}  // namespace activesense
