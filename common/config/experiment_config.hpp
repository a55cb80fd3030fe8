// The experiment configuration (JSON): world, filter, control, reward and episode parameters plus
// the learning protocol, every field optional with the paper's (or the simulator spec's) default.
// Unknown keys and out-of-range values are errors with a message naming the field, never ignored.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "episode/episode_params.hpp"
#include "policy/sensing_policy.hpp"
#include "status/result.hpp"

namespace activesense {

struct TrainingParams {
  int episodes_per_batch = 50;
  int max_batches = 40;
  double epsilon = 0.1;
  double gamma = 0.9;
  double tolerance = 0.01;
  int max_iterations = 30;
  // Not in the paper (which has no regulariser): the random first batch leaves some (action,
  // ball-distance interval) blocks unvisited, so A is singular without it. Small next to the
  // thousands of samples a visited block gets; it holds unvisited weights at 0.
  double ridge = 0.01;
  int ball_held_block = 0;  // 1: the basis beyond the paper with a block for the held ball
  int entropy_squares = 0;  // 1: the basis beyond the paper with the entropies' squares
};

template <class P, class F>
void for_each_training_param(P& p, F&& f) {
  f("episodes_per_batch", p.episodes_per_batch, 1, 1000000);
  f("max_batches", p.max_batches, 1, 100000);
  f("epsilon", p.epsilon, 0.0, 1.0);
  f("gamma", p.gamma, 0.0, 0.999999);
  f("tolerance", p.tolerance, 0.0, 1e6);
  f("max_iterations", p.max_iterations, 1, 10000);
  f("ridge", p.ridge, 0.0, 1e9);
  f("ball_held_block", p.ball_held_block, 0, 1);
  f("entropy_squares", p.entropy_squares, 0, 1);
}

// What follows training in an experiment (the paper's section V, as scripts/run did it in
// process): each baseline tuned on the tuning seed (every candidate of evaluation's
// tune_candidates, best = highest mean return), then the learned policy, the tuned baselines and
// the `also` strategies (untuned) evaluated on the same evaluation seeds. It does not change
// training: `activesense train` leaves it out of its config.json.
struct EvaluationParams {
  bool enabled = true;
  std::uint64_t tuning_seed = 1001;
  int tuning_episodes = 300;
  std::uint64_t evaluation_seed = 2001;
  int evaluation_episodes = 1000;
  std::vector<std::string> baselines = {"pointing", "panning", "greedy"};  // tuned
  std::vector<std::string> also = {"ball"};  // untuned: random | ball | always-ACTION | a baseline
  // Thresholds the panning and pointing sweeps try (nats); empty: tune_candidates' default grid.
  // Not for greedy (its weight grid is fixed).
  std::vector<double> tuning_values;
};

// random | ball | pointing | panning | greedy | always-ACTION: the strategies of
// make_policy_from_spec that read no file (an experiment's `also`, a worker's evaluation task).
bool is_fileless_strategy(std::string_view name);

inline constexpr int kMaxEvaluationEpisodes = 1'000'000;
inline constexpr std::size_t kMaxTuningValues = 100;

struct ExperimentConfig {
  std::string name = "paper";
  std::uint64_t seed = 1;
  EpisodeConfig episode;
  TrainingParams training;
  ThresholdParams panning{1.0};
  ThresholdParams pointing{1.0};
  GreedyParams greedy;
  EvaluationParams evaluation;
};

// What one experiment may hold in memory: a learner keeps every transition of the experiment
// (SampleSet), an evaluation every episode's states. Fixed rather than read from the machine so
// that a configuration is valid or not everywhere the same (a learner and its workers agree); 8 GiB
// fits a modest machine beside its workers.
inline constexpr std::uint64_t kMemoryBudgetBytes = std::uint64_t{8} << 30;

// The decisions of the longest episode the configuration allows (the last state included).
std::uint64_t max_transitions_per_episode(const EpisodeConfig& c);
// Memory of one stored transition: in a SampleSet (its next state and φ(s, a) at its largest) and
// in an EpisodeResult (its state, action and reward).
std::uint64_t sample_bytes_per_transition();
std::uint64_t episode_bytes_per_transition();

// Checks across fields: every minimum below its maximum, start placements feasible on the field
// (sim/start_placement.hpp), the experiment's samples within kMemoryBudgetBytes. config_from_json
// runs it; run it again after overriding fields (flags, tuned settings). Messages name the fields.
Status validate_config(const ExperimentConfig& c);
// Refuses holding `episodes` episodes' results at once beyond kMemoryBudgetBytes; `what` names
// the input that asked for them (e.g. "--episodes").
Status check_episode_memory(const ExperimentConfig& c, std::uint64_t episodes,
                            const std::string& what);

// Every number must be finite and within its field's range; integer fields whole; unknown keys
// and wrong types are errors naming the field.
Result<ExperimentConfig> config_from_json(const nlohmann::json& j);
// The file's problems (missing, a directory, empty, not JSON) are errors naming the path.
Result<ExperimentConfig> read_config_file(const std::string& path);
nlohmann::json config_to_json(const ExperimentConfig& c);

}  // namespace activesense
