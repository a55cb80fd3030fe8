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
#include "evaluation/paired.hpp"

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

// How often a strategy chose each action, by estimated ball distance d_b, and (the opponent
// scenario) by o_d, the estimated distance of the opponent near the ball, over all decisions and
// over those with the ball estimated within kNearBallCm (where the paper says the learned policy
// watches the ball when the opponent is close).
inline constexpr std::array<double, 4> kProfileEdgesCm = {30.0, 60.0, 100.0, 200.0};
inline constexpr std::array<double, 4> kOpponentEdgesCm = {30.0, 60.0, 100.0, 200.0};
inline constexpr double kNearBallCm = 60.0;
struct ActionProfile {
  using Counts = std::array<long, kSensingActionCount>;
  std::array<Counts, kProfileEdgesCm.size() + 1> counts{};
  std::array<Counts, kOpponentEdgesCm.size() + 1> by_opponent{};
  std::array<Counts, kOpponentEdgesCm.size() + 1> by_opponent_near_ball{};
  // The same, only decisions made before the opponent's one kick (the paper's reason to watch:
  // after the kick there is no kick left to see).
  std::array<Counts, kOpponentEdgesCm.size() + 1> by_opponent_near_ball_before_kick{};
  void add(const EpisodeResult& e);
};

struct Evaluation {
  std::string policy;
  bool opponent = false;  // the opponent profile is written only then
  Summary summary;
  ActionProfile profile;
  std::vector<EpisodeRecord> episodes;  // in episode index order
};

// Runs `episodes` episodes (random starts) or the 45 of the robot protocol; fails as
// run_episodes does.
Result<Evaluation> evaluate(const EpisodeConfig& config, const SensingPolicy& policy,
                            const std::string& name, Protocol protocol, std::uint64_t seed,
                            int episodes, int threads,
                            const std::function<void(int, int)>& progress = {});

// {"policy", "summary", "profile", "opponent_profile" (with the opponent: {"all": [...],
// "ball_within_cm": 60, "near_ball": [...], "near_ball_before_kick": [...]}), "episodes"
// (episode_records_to_json)}.
nlohmann::json evaluation_to_json(const Evaluation& e);
// The paired rows of `evaluate`: results[0] against each of the others, in order.
Result<std::vector<PairedComparison>> paired_against_first(const std::vector<Evaluation>& results);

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
