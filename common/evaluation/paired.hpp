// Paired comparisons of two strategies run on the same episode seeds (episode i of both on the
// seed of index i): the mean per-episode return difference with its Student t interval, and the
// exact two-sided McNemar test on goals (only the episodes where exactly one of them scored
// count). Pairing removes the variance the seeds share, so far smaller differences show than
// with the two strategies' separate intervals.
#pragma once

#include <optional>
#include <span>
#include <vector>

#include "status/result.hpp"

namespace activesense {

// The p-quantile of Student's t distribution with df > 0 degrees of freedom (0 < p < 1).
double student_t_quantile(double p, double df);

struct PairedReturnDifference {
  int episodes = 0;
  double mean = 0.0;  // mean of a_i - b_i
  // The 95 % t interval of the mean difference; none below two episodes.
  std::optional<double> ci95_low, ci95_high;
};
// An error when the two have different lengths or are empty.
Result<PairedReturnDifference> paired_return_difference(std::span<const double> returns_a,
                                                        std::span<const double> returns_b);

struct McNemar {
  int a_only = 0;  // episodes a scored in and b did not
  int b_only = 0;
  double p = 1.0;  // exact two-sided (binomial, 1/2, a_only + b_only trials)
};
double mcnemar_exact_p(int a_only, int b_only);
Result<McNemar> mcnemar_on_goals(const std::vector<bool>& goals_a,
                                 const std::vector<bool>& goals_b);

}  // namespace activesense
