// Generic, already featurized LSPI samples: the `activesense lspi --format features` file, so the
// solver can be checked against other LSPI implementations on problems that are not RoboCup's.
// One sample per line (JSON), blank lines skipped:
//   {"phi": [[i, v], ...], "r": R, "absorbing": false, "next": [[[i, v], ...], ...]}
// with one sparse list of [index, value] pairs per action in "next" (ignored, and optional, when
// absorbing). Indices lie in 0..K-1, values and rewards are finite and at most 1e6 in magnitude
// (squared in A, larger ones overflow long before they mean anything; real features are scaled near
// 1). A FeatureSamples is filled by one thread; afterwards its problem() is read-only (lspi.hpp).
#pragma once

#include <cstdint>
#include <iosfwd>
#include <vector>

#include "config/experiment_config.hpp"
#include "lspi/lspi.hpp"
#include "status/result.hpp"

namespace activesense {

// Bytes LSPI holds at once on K features: about six K x K matrices of doubles (C, D, A, its copy,
// the LU factors and a partial sum).
double lspi_bytes(int feature_count);

// K features and M actions that a run can hold: K in 1..1,000,000 with LSPI's matrices within
// kMemoryBudgetBytes, M in 1..256 (lspi::Problem); the error says how much K needs.
Status check_feature_shape(int feature_count, int action_count);

class FeatureSamples;

// Appends the lines of `in` to `samples`; an error names the line and leaves `samples` unusable.
// The samples read so far and LSPI's matrices must stay within `memory_budget_bytes`: a file
// beyond it is refused at the line that crosses it, before it is held. No samples is an error.
Status read_feature_samples(std::istream& in, FeatureSamples& samples,
                            std::uint64_t memory_budget_bytes = kMemoryBudgetBytes);

class FeatureSamples {
 public:
  FeatureSamples(int feature_count, int action_count);
  // The solver's callback refers to this object's arrays, so it stays where it was made.
  FeatureSamples(const FeatureSamples&) = delete;
  FeatureSamples& operator=(const FeatureSamples&) = delete;

  const lspi::Problem& problem() const { return problem_; }
  std::size_t size() const { return problem_.size(); }
  // φ(s′, a′) of sample `sample`'s next state (empty when the sample is absorbing).
  int next_features(std::int64_t sample, int action, int* idx, double* val) const;

 private:
  friend Status read_feature_samples(std::istream&, FeatureSamples&, std::uint64_t);
  lspi::Problem problem_;
  std::vector<std::int64_t> next_offset_{0};  // (sample * actions + action) -> entries
  std::vector<int> next_index_;
  std::vector<double> next_value_;
};

}  // namespace activesense
