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

double student_t_two_sided_p(double t, double df) {
  if (std::isnan(t)) return 1.0;
  if (std::isinf(t)) return 0.0;
  return regularised_beta(df / 2.0, 0.5, df / (df + t * t));
}

Result<PairedReturnDifference> paired_return_difference(std::span<const double> a,
                                                        std::span<const double> b) {
  using R = Result<PairedReturnDifference>;
  if (a.size() != b.size())
    return R::failure("paired returns: " + std::to_string(a.size()) + " against " +
                      std::to_string(b.size()) + " episodes");
  if (a.empty()) return R::failure("paired returns: no episodes");
  for (std::size_t i = 0; i < a.size(); ++i)
    if (!std::isfinite(a[i]) || !std::isfinite(b[i]))
      return R::failure("paired returns: episode " + std::to_string(i) +
                        "'s return is not a finite number");
  PairedReturnDifference out;
  out.episodes = static_cast<int>(a.size());
  const double n = static_cast<double>(a.size());
  double sum = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) sum += a[i] - b[i];
  out.mean = sum / n;
  if (a.size() < 2) return out;
  double squares = 0.0;  // two passes: the differences can be large beside their spread
  for (std::size_t i = 0; i < a.size(); ++i) squares += std::pow(a[i] - b[i] - out.mean, 2);
  const double se = std::sqrt(squares / (n - 1.0) / n);
  const double half = student_t_quantile(0.975, n - 1.0) * se;
  out.ci95_low = out.mean - half;
  out.ci95_high = out.mean + half;
  if (se > 0.0)
    out.p = student_t_two_sided_p(out.mean / se, n - 1.0);
  else
    out.p = out.mean == 0.0 ? 1.0 : 0.0;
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

Result<McNemar> mcnemar_exact(const std::vector<bool>& a, const std::vector<bool>& b) {
  if (a.size() != b.size())
    return Result<McNemar>::failure("McNemar: " + std::to_string(a.size()) + " against " +
                                    std::to_string(b.size()) + " episodes");
  McNemar m;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (a[i] && !b[i]) ++m.a_only;
    if (b[i] && !a[i]) ++m.b_only;
  }
  m.p = mcnemar_exact_p(m.a_only, m.b_only);
  if (a.empty()) return m;
  std::vector<double> da(a.begin(), a.end()), db(b.begin(), b.end());
  auto d = paired_return_difference(da, db);
  if (!d) return d.error_value("McNemar: ");
  m.rate_difference = d->mean;
  m.ci95_low = d->ci95_low;
  m.ci95_high = d->ci95_high;
  return m;
}

EpisodeRecord episode_record(const EpisodeResult& e, int index) {
  return {index, e.seed, e.outcome, e.total_return, e.duration_s, e.transition_count()};
}

std::vector<EpisodeRecord> episode_records(const std::vector<EpisodeResult>& episodes) {
  std::vector<EpisodeRecord> out;
  out.reserve(episodes.size());
  for (std::size_t i = 0; i < episodes.size(); ++i)
    out.push_back(episode_record(episodes[i], static_cast<int>(i)));
  return out;
}

namespace {

std::vector<bool> events(const std::vector<EpisodeRecord>& episodes, Outcome outcome) {
  std::vector<bool> v;
  v.reserve(episodes.size());
  for (const auto& e : episodes) v.push_back(e.outcome == outcome);
  return v;
}

int count(const std::vector<EpisodeRecord>& episodes, Outcome outcome) {
  int n = 0;
  for (const auto& e : episodes) n += e.outcome == outcome;
  return n;
}

nlohmann::json interval_json(const std::optional<double>& lo, const std::optional<double>& hi) {
  if (lo && hi) return {*lo, *hi};
  return nullptr;
}

nlohmann::json mcnemar_json(const McNemar& m, int a, int b) {
  return {{"test", "McNemar exact"},
          {"a", a},
          {"b", b},
          {"a_only", m.a_only},
          {"b_only", m.b_only},
          {"mcnemar_p", m.p},
          {"rate_difference", m.rate_difference},
          {"ci95", interval_json(m.ci95_low, m.ci95_high)}};
}
}  // namespace

Result<PairedComparison> paired_comparison(const std::string& a,
                                           const std::vector<EpisodeRecord>& ea,
                                           const std::string& b,
                                           const std::vector<EpisodeRecord>& eb) {
  using R = Result<PairedComparison>;
  const std::string who = a + " against " + b + ": ";
  if (ea.size() != eb.size())
    return R::failure(who + "not the same episodes (" + std::to_string(ea.size()) + " against " +
                      std::to_string(eb.size()) + "), refused for pairing");
  for (std::size_t i = 0; i < ea.size(); ++i)
    if (ea[i].seed != eb[i].seed || ea[i].index != eb[i].index)
      return R::failure(who + "episode " + std::to_string(i) + " is not the same episode (index " +
                        std::to_string(ea[i].index) + " seed " + std::to_string(ea[i].seed) +
                        " against index " + std::to_string(eb[i].index) + " seed " +
                        std::to_string(eb[i].seed) + "), refused for pairing");
  std::vector<double> ra, rb;
  for (const auto& e : ea) ra.push_back(e.total_return);
  for (const auto& e : eb) rb.push_back(e.total_return);
  auto d = paired_return_difference(ra, rb);
  if (!d) return d.error_value(who);
  auto goals = mcnemar_exact(events(ea, Outcome::kGoal), events(eb, Outcome::kGoal));
  if (!goals) return goals.error_value(who);
  auto lost = mcnemar_exact(events(ea, Outcome::kLostBall), events(eb, Outcome::kLostBall));
  if (!lost) return lost.error_value(who);
  return PairedComparison{a, b, d.value(), goals.value(), lost.value()};
}

nlohmann::json paired_comparison_to_json(const PairedComparison& c,
                                         const std::vector<EpisodeRecord>& ea,
                                         const std::vector<EpisodeRecord>& eb) {
  const PairedReturnDifference& d = c.return_difference;
  const nlohmann::json ci = interval_json(d.ci95_low, d.ci95_high);
  const nlohmann::json p = d.p ? nlohmann::json(*d.p) : nlohmann::json(nullptr);
  return {{"a", c.a},
          {"b", c.b},
          {"episodes", d.episodes},
          {"return_difference", {{"test", "paired t"}, {"mean", d.mean}, {"ci95", ci}, {"p", p}}},
          {"goals", mcnemar_json(c.goals, count(ea, Outcome::kGoal), count(eb, Outcome::kGoal))},
          {"lost_balls", mcnemar_json(c.lost_balls, count(ea, Outcome::kLostBall),
                                      count(eb, Outcome::kLostBall))}};
}

nlohmann::json episode_records_to_json(const std::vector<EpisodeRecord>& episodes) {
  static constexpr char kLetters[kOutcomeCount] = {'G', 'M', 'K', 'L', 'T'};
  nlohmann::json index = nlohmann::json::array(), seed = nlohmann::json::array(),
                 goal = nlohmann::json::array(), lost = nlohmann::json::array(),
                 ret = nlohmann::json::array(), duration = nlohmann::json::array(),
                 decisions = nlohmann::json::array();
  std::string outcome;
  for (const auto& e : episodes) {
    index.push_back(e.index);
    seed.push_back(e.seed);
    outcome += kLetters[static_cast<int>(e.outcome)];
    goal.push_back(e.outcome == Outcome::kGoal ? 1 : 0);
    lost.push_back(e.outcome == Outcome::kLostBall ? 1 : 0);
    ret.push_back(e.total_return);
    duration.push_back(e.duration_s);
    decisions.push_back(e.decisions);
  }
  return {{"index", index},    {"seed", seed},  {"outcome", outcome},     {"goal", goal},
          {"lost_ball", lost}, {"return", ret}, {"duration_s", duration}, {"decisions", decisions}};
}

}  // namespace activesense
