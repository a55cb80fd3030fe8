// Paired comparisons of two strategies run on the same episode seeds (episode i of both on the
// seed of index i): the mean per-episode return difference with its Student t interval and
// two-sided p-value, and exact two-sided McNemar tests on goals and on lost balls (only the
// episodes where exactly one of the two scored, or lost the ball, count). Pairing removes the
// variance the seeds share, so far smaller differences show than with the two strategies'
// separate intervals. `activesense evaluate` and the cluster's results_json both build their
// paired rows with paired_comparison and write them with paired_comparison_to_json.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "episode/episode.hpp"
#include "status/result.hpp"

namespace activesense {

// The p-quantile of Student's t distribution with df > 0 degrees of freedom (0 < p < 1).
double student_t_quantile(double p, double df);
// P(|T| >= |t|) for T ~ Student t with df > 0 degrees of freedom.
double student_t_two_sided_p(double t, double df);

struct PairedReturnDifference {
  int episodes = 0;
  double mean = 0.0;  // mean of a_i - b_i
  // The 95 % t interval of the mean difference and the two-sided p-value of "mean 0"; none
  // below two episodes. Differences without spread give a zero-width interval and p 1 (all
  // zero) or 0.
  std::optional<double> ci95_low, ci95_high, p;
};
// An error when the two have different lengths, are empty, or hold a NaN or infinity.
Result<PairedReturnDifference> paired_return_difference(std::span<const double> returns_a,
                                                        std::span<const double> returns_b);

struct McNemar {
  int a_only = 0;  // episodes where the event happened to a and not to b
  int b_only = 0;
  double p = 1.0;  // exact two-sided (binomial, 1/2, a_only + b_only trials)
  // The difference in the event's rate, (a_only - b_only) / episodes, and its 95 % interval: the
  // paired t interval of the per-episode differences (1, 0 or -1), i.e. the Wald interval of
  // paired proportions with n - 1 and a t quantile. None below two episodes.
  double rate_difference = 0.0;
  std::optional<double> ci95_low, ci95_high;
};
double mcnemar_exact_p(int a_only, int b_only);
// The event (a goal, a lost ball) per episode of a and of b; an error when the lengths differ.
Result<McNemar> mcnemar_exact(const std::vector<bool>& events_a, const std::vector<bool>& events_b);

// What pairing needs of one episode (and what `evaluate --json` lists per episode).
struct EpisodeRecord {
  int index = 0;  // the episode's index in its strategy's run (its seed is episode_seed(S, index))
  std::uint64_t seed = 0;
  Outcome outcome = Outcome::kTimeLimit;
  double total_return = 0.0;
  double duration_s = 0.0;
  int decisions = 0;  // sensing decisions (transitions); 0 where only the facts are known
};
EpisodeRecord episode_record(const EpisodeResult& e, int index);
std::vector<EpisodeRecord> episode_records(const std::vector<EpisodeResult>& episodes);

struct PairedComparison {
  std::string a, b;
  PairedReturnDifference return_difference;
  McNemar goals, lost_balls;
};
// Refuses (naming the first mismatch) two runs that are not the same episodes: different counts,
// or an index whose seeds or episode indices differ. A NaN or infinite return is refused too.
Result<PairedComparison> paired_comparison(const std::string& a,
                                           const std::vector<EpisodeRecord>& episodes_a,
                                           const std::string& b,
                                           const std::vector<EpisodeRecord>& episodes_b);
// {"a", "b", "episodes", "return_difference": {"test": "paired t", "mean", "ci95": [lo, hi] |
// null, "p"}, "goals": {"test": "McNemar exact", "a", "b", "a_only", "b_only", "mcnemar_p"},
// "lost_balls": {same}}; "a" and "b" in goals and lost_balls are the two strategies' counts, plus
// "rate_difference" and its "ci95" ([lo, hi] | null).
nlohmann::json paired_comparison_to_json(const PairedComparison& c,
                                         const std::vector<EpisodeRecord>& episodes_a,
                                         const std::vector<EpisodeRecord>& episodes_b);

// The per-episode records as columns (compact for 1,000s of episodes): {"index": [...], "seed":
// [...], "outcome": "GMKLT..." (one letter an episode: goal, miss, kick failure, lost ball, time
// limit), "goal": [0|1...], "lost_ball": [0|1...], "return": [...], "duration_s": [...],
// "decisions": [...]}.
nlohmann::json episode_records_to_json(const std::vector<EpisodeRecord>& episodes);

}  // namespace activesense
