// LSTDQ and LSPI (Lagoudakis & Parr 2003; the paper's section III) over sparse features. Knows
// nothing of RoboCup. The caller gives, per sample, the sparse φ(s, a), the reward, an absorbing
// flag and the id of the next state; a callback yields φ(s′, a′) for any next state and action.
// Returns the weights, A and b, the iteration count and the weight change ‖Δw‖₂ of every iteration.
//  - A = Σ φ(s,a)(φ(s,a) − γ φ(s′, π(s′)))ᵀ (+ ridge·I, + a prior A), b = Σ φ(s,a) r (+ a prior b),
//    accumulated sparsely; ΦᵀΦ and b are computed once per call since they do not depend on π
//    (ΦᵀΦ as its upper triangle when every φ lists its features in ascending order).
//  - π(s′) is evaluated once per distinct next-state id: samples that name the same id share it.
//  - Solved with an LU decomposition (never an explicit inverse); a singular A is an error.
//  - π(s′) = argmax_a φ(s′,a)·w with ties to the lowest action index.
//  - Results are bit-identical for any thread count: samples are summed in two fixed chunks
//    whose matrices are added in order (so at most two solver threads are useful).
// Thread-safe for distinct Problems; a Problem is read-only during a call.
#pragma once

#include <Eigen/Dense>
#include <cstdint>
#include <functional>
#include <vector>

#include "status/result.hpp"

namespace activesense::lspi {

struct Problem {
  int feature_count = 0;
  int action_count = 0;  // at most 256
  // φ(s, a) of sample t: entries [phi_offset[t], phi_offset[t + 1]) of phi_index / phi_value.
  std::vector<std::int64_t> phi_offset{0};
  std::vector<int> phi_index;
  std::vector<double> phi_value;
  std::vector<double> reward;
  std::vector<std::uint8_t> absorbing;
  std::vector<std::int64_t> next_state;
  // Writes φ(next_state, action) into idx/val (room for max_next_nonzeros) and returns the count.
  std::function<int(std::int64_t next_state, int action, int* idx, double* val)> next_features;
  int max_next_nonzeros = 0;

  std::size_t size() const { return reward.size(); }
  // Appends one sample; φ(s, a) given as parallel index/value arrays.
  void add(const int* idx, const double* val, int count, double r, bool is_absorbing,
           std::int64_t next);
};

struct Options {
  double gamma = 0.9;
  double tolerance = 0.01;  // stop when ‖Δw‖₂ falls below it
  int max_iterations = 20;
  double ridge = 0.0;
  int threads = 1;
  // Sums a sample's products a vector at a time where its row vector spans few columns and the
  // CPU has AVX2 or AVX-512 (the same bits as without; off for comparisons and benchmarks).
  bool vector_rows = true;
};

struct Prior {
  Eigen::MatrixXd A;
  Eigen::VectorXd b;
};

struct Solution {
  Eigen::VectorXd weights;
  Eigen::MatrixXd A;
  Eigen::VectorXd b;
  int iterations = 0;
  std::vector<double> weight_change;  // ‖Δw‖₂ of each iteration
  bool converged = false;
};

// One policy evaluation of the greedy policy of `policy_weights`.
Result<Solution> lstdq(const Problem& problem, const Eigen::VectorXd& policy_weights,
                       const Options& options, const Prior* prior = nullptr);

// Policy iteration from `initial_weights` until ‖Δw‖₂ < tolerance or max_iterations.
Result<Solution> lspi(const Problem& problem, const Eigen::VectorXd& initial_weights,
                      const Options& options, const Prior* prior = nullptr);

}  // namespace activesense::lspi
