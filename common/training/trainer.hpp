// The paper's learning protocol (section V-A) as a state machine that does not run episodes
// itself, so the single-process `activesense train` and the distributed learner drive the same
// code: batches of episodes (the first with a random policy, later ones ε-greedy around the current
// policy); after each batch, LSPI to a fixed point on all samples so far, started from the previous
// weights. Episodes must be handed in whole batches in episode-index order; then the weights depend
// only on the configuration, never on who ran the episodes or how many threads did.
// Warm start (the paper's opponent experiment): A and b, and the acting weights, of an earlier run.
#pragma once

#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "config/experiment_config.hpp"
#include "episode/batch.hpp"
#include "lspi/lspi.hpp"
#include "policy/policy_file.hpp"
#include "training/samples.hpp"

namespace activesense {

struct BatchReport {
  int batch = 0;
  std::uint64_t first_episode = 0;
  std::int64_t behaviour_policy_version = 0;  // 0: the random policy of the first batch
  Summary summary;                            // of the batch's own episodes
  int lspi_iterations = 0;
  std::vector<double> weight_change;  // ‖Δw‖₂ per LSPI iteration
  bool converged = false;
  std::size_t samples = 0;  // all samples after the batch
  double episodes_wall_s = 0.0;
  double lspi_wall_s = 0.0;
  std::int64_t policy_version = 0;  // the policy published after this batch
};

nlohmann::json batch_report_to_json(const BatchReport& r);

// What a warm start carries: the prior's A and b and the weights to act with at first.
struct WarmStart {
  Basis basis;
  lspi::Prior prior;
  std::vector<double> weights;
};

nlohmann::json warm_start_to_json(const WarmStart& w);
Result<WarmStart> warm_start_from_json(const nlohmann::json& j);
// Maps a warm start into another basis with the same tilings: a 324-feature state into the
// 486-feature opponent basis gets zero rows and columns (and weights) for v_b, o_d, o_u.
Result<WarmStart> embed_warm_start(const WarmStart& from, const Basis& to);

class Trainer {
 public:
  explicit Trainer(const ExperimentConfig& config, int solver_threads = 1);
  // Before the first batch: start from an earlier run's A, b and weights (same basis; see
  // embed_warm_start).
  Status set_warm_start(const WarmStart& warm_start);

  int next_batch() const { return next_batch_; }
  bool finished() const { return next_batch_ >= config_.training.max_batches; }
  int episodes_per_batch() const { return config_.training.episodes_per_batch; }
  std::uint64_t first_episode_of(int batch) const {
    return static_cast<std::uint64_t>(batch) * config_.training.episodes_per_batch;
  }
  // 0 until the first LSPI solve (or a warm start, which is version 1's starting point).
  std::int64_t policy_version() const { return policy_version_; }
  const std::vector<double>& weights() const { return weights_; }
  const Basis& basis() const { return samples_.basis(); }
  const SampleSet& samples() const { return samples_; }
  const ExperimentConfig& config() const { return config_; }

  // The policy that generates the next batch: random for the first batch of a cold start,
  // otherwise ε-greedy around the current weights.
  std::unique_ptr<SensingPolicy> behaviour_policy() const;
  // The current greedy policy as a file a robot can load.
  PolicyFile policy_file() const;
  // The state a later run can warm-start from.
  WarmStart warm_start() const;

  // Adds one whole batch (episodes_per_batch results, first_episode_of(next_batch()) onward, in
  // index order) and runs LSPI. On a solver error nothing changes and the batch can be retried.
  Result<BatchReport> complete_batch(const std::vector<EpisodeResult>& episodes,
                                     double episodes_wall_s = 0.0);

 private:
  ExperimentConfig config_;
  SampleSet samples_;
  std::vector<double> weights_;
  lspi::Prior prior_;
  bool has_prior_ = false;
  Eigen::MatrixXd last_A_;  // A and b of the last solve, for warm_start()
  Eigen::VectorXd last_b_;
  std::int64_t policy_version_ = 0;
  int next_batch_ = 0;
  int solver_threads_ = 1;
};

}  // namespace activesense
