// Experience for LSPI from this project's episodes: the augmented states of every transition kept
// in the order they were added (episode-index order), their features φ(s, a) under one basis, and
// φ(s′, a′) computed on demand from the stored next state. Also the logged-sample file (JSON
// lines) that `activesense lspi` reads and `activesense train --save-samples` writes:
//   {"s": STATE, "a": "ball", "r": -0.05, "absorbing": false, "s_next": STATE}
// with STATE as in policy/state_json.hpp ("s_next" may be omitted when absorbing).
#pragma once

#include <cstdint>
#include <iosfwd>
#include <string>
#include <vector>

#include "episode/episode.hpp"
#include "lspi/lspi.hpp"
#include "policy/basis.hpp"
#include "status/result.hpp"

namespace activesense {

class SampleSet {
 public:
  explicit SampleSet(Basis basis);
  // The solver's callback refers to this object's states, so it stays where it was made.
  SampleSet(const SampleSet&) = delete;
  SampleSet& operator=(const SampleSet&) = delete;

  // Appends every transition of an episode (its last one absorbing).
  void add_episode(const EpisodeResult& episode);
  void add(const AugmentedState& s, SensingAction a, double reward, bool absorbing,
           const AugmentedState& next);

  // Drops everything after the first `transitions` samples (`episodes` is the new episode count).
  void truncate(std::size_t transitions, std::size_t episodes);

  const Basis& basis() const { return basis_; }
  const lspi::Problem& problem() const { return problem_; }
  std::size_t size() const { return problem_.size(); }
  std::size_t episodes() const { return episodes_; }

 private:
  Basis basis_;
  std::vector<AugmentedState> next_states_;
  lspi::Problem problem_;
  std::size_t episodes_ = 0;
};

// Writes the transitions of an episode as sample lines.
void write_sample_lines(std::ostream& out, const EpisodeResult& episode);

// Reads sample lines into `samples`; an error names the line. Blank lines are skipped.
Status read_sample_lines(std::istream& in, SampleSet& samples);

}  // namespace activesense
