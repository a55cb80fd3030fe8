// Paired statistics; see paired.hpp.
#include "evaluation/paired.hpp"

#include <algorithm>
#include <cmath>
#include <string>

namespace activesense {
namespace {

// The continued fraction of the regularised incomplete beta function (modified Lentz), good for
// x < (a + 1) / (a + b + 2).
double beta_fraction(double a, double b, double x) {
  constexpr double kTiny = 1e-300;
  const auto guard = [](double v) { return std::fabs(v) < kTiny ? kTiny : v; };
  double c = 1.0;
  double d = 1.0 / guard(1.0 - (a + b) * x / (a + 1.0));
  double f = d;
  for (int m = 1; m <= 1000; ++m) {
    // The even step, then the odd one.
    const double even = m * (b - m) * x / ((a + 2.0 * m - 1.0) * (a + 2.0 * m));
    d = 1.0 / guard(1.0 + even * d);
    c = guard(1.0 + even / c);
    f *= d * c;
    const double odd = -(a + m) * (a + b + m) * x / ((a + 2.0 * m) * (a + 2.0 * m + 1.0));
    d = 1.0 / guard(1.0 + odd * d);
    c = guard(1.0 + odd / c);
    const double step = d * c;
    f *= step;
    if (std::fabs(step - 1.0) < 1e-15) break;
  }
  return f;
}

// I_x(a, b).
double regularised_beta(double a, double b, double x) {
  if (x <= 0.0) return 0.0;
  if (x >= 1.0) return 1.0;
  const double front = std::exp(std::lgamma(a + b) - std::lgamma(a) - std::lgamma(b) +
                                a * std::log(x) + b * std::log1p(-x));
  if (x < (a + 1.0) / (a + b + 2.0)) return front * beta_fraction(a, b, x) / a;
  return 1.0 - front * beta_fraction(b, a, 1.0 - x) / b;
}

// P(T <= t) for t >= 0.
double student_t_cdf_upper_half(double t, double df) {
  return 1.0 - 0.5 * regularised_beta(df / 2.0, 0.5, df / (df + t * t));
}

}  // namespace

double student_t_quantile(double p, double df) {
  if (p == 0.5) return 0.0;
  if (p < 0.5) return -student_t_quantile(1.0 - p, df);
  double lo = 0.0, hi = 1.0;
  while (student_t_cdf_upper_half(hi, df) < p && hi < 1e300) hi *= 2.0;
  for (int i = 0; i < 200 && hi - lo > 1e-15 * hi; ++i) {
    const double mid = 0.5 * (lo + hi);
    (student_t_cdf_upper_half(mid, df) < p ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

Result<PairedReturnDifference> paired_return_difference(std::span<const double> a,
                                                        std::span<const double> b) {
  using R = Result<PairedReturnDifference>;
  if (a.size() != b.size())
    return R::failure("paired returns: " + std::to_string(a.size()) + " against " +
                      std::to_string(b.size()) + " episodes");
  if (a.empty()) return R::failure("paired returns: no episodes");
  PairedReturnDifference out;
  out.episodes = static_cast<int>(a.size());
  const double n = static_cast<double>(a.size());
  double sum = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) sum += a[i] - b[i];
  out.mean = sum / n;
  if (a.size() < 2) return out;
  double squares = 0.0;  // two passes: the differences can be large beside their spread
  for (std::size_t i = 0; i < a.size(); ++i) squares += std::pow(a[i] - b[i] - out.mean, 2);
  const double half = student_t_quantile(0.975, n - 1.0) * std::sqrt(squares / (n - 1.0) / n);
  out.ci95_low = out.mean - half;
  out.ci95_high = out.mean + half;
  return out;
}

double mcnemar_exact_p(int a_only, int b_only) {
  const int n = a_only + b_only;
  const int k = std::min(a_only, b_only);
  if (n == 0 || 2 * k == n) return 1.0;
  // 2 P(X <= k), X ~ Binomial(n, 1/2), summed in logs: 0.5^n underflows beyond ~1,000 trials.
  double tail = 0.0;
  for (int i = 0; i <= k; ++i)
    tail += std::exp(std::lgamma(n + 1.0) - std::lgamma(i + 1.0) - std::lgamma(n - i + 1.0) -
                     n * std::log(2.0));
  return std::min(1.0, 2.0 * tail);
}

Result<McNemar> mcnemar_on_goals(const std::vector<bool>& a, const std::vector<bool>& b) {
  if (a.size() != b.size())
    return Result<McNemar>::failure("paired goals: " + std::to_string(a.size()) + " against " +
                                    std::to_string(b.size()) + " episodes");
  McNemar m;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (a[i] && !b[i]) ++m.a_only;
    if (b[i] && !a[i]) ++m.b_only;
  }
  m.p = mcnemar_exact_p(m.a_only, m.b_only);
  return m;
}

}  // namespace activesense
