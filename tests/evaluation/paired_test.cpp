// Paired statistics against values computed by hand (and t quantiles from the tables), and
// against formulas other than the code's: the t distribution's closed forms for 1 and 2 degrees
// of freedom, binomial tails from Pascal's triangle.
#include "evaluation/paired.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>

namespace activesense {
namespace {

TEST(StudentT, QuantilesMatchTheTables) {
  EXPECT_NEAR(student_t_quantile(0.975, 1), 12.706204736, 1e-8);
  EXPECT_NEAR(student_t_quantile(0.975, 2), 4.302652730, 1e-8);
  EXPECT_NEAR(student_t_quantile(0.975, 3), 3.182446305, 1e-8);
  EXPECT_NEAR(student_t_quantile(0.975, 10), 2.228138852, 1e-8);
  EXPECT_NEAR(student_t_quantile(0.975, 999), 1.962341461, 1e-8);
  EXPECT_NEAR(student_t_quantile(0.95, 5), 2.015048373, 1e-8);
  EXPECT_NEAR(student_t_quantile(0.025, 3), -3.182446305, 1e-8);
  EXPECT_EQ(student_t_quantile(0.5, 7), 0.0);
}

TEST(PairedReturns, MeanAndTIntervalByHand) {
  // Differences 1, 2, 2, 3: mean 2, sd sqrt(2/3), se sqrt(2/3)/2, t(0.975, 3) 3.182446305.
  const std::vector<double> a = {1, 2, 3, 4}, b = {0, 0, 1, 1};
  auto d = paired_return_difference(a, b);
  ASSERT_TRUE(d) << d.error();
  EXPECT_EQ(d->episodes, 4);
  EXPECT_DOUBLE_EQ(d->mean, 2.0);
  const double half = 3.182446305 * std::sqrt(2.0 / 3.0) / 2.0;
  ASSERT_TRUE(d->ci95_low && d->ci95_high);
  EXPECT_NEAR(*d->ci95_low, 2.0 - half, 1e-8);
  EXPECT_NEAR(*d->ci95_high, 2.0 + half, 1e-8);
  // Equal differences: no spread, the interval is the point.
  auto same = paired_return_difference(std::vector<double>{5, 6}, std::vector<double>{4, 5});
  ASSERT_TRUE(same);
  EXPECT_DOUBLE_EQ(*same->ci95_low, 1.0);
  EXPECT_DOUBLE_EQ(*same->ci95_high, 1.0);
  // One episode: a mean and no interval.
  auto one = paired_return_difference(std::vector<double>{-3}, std::vector<double>{-1});
  ASSERT_TRUE(one);
  EXPECT_DOUBLE_EQ(one->mean, -2.0);
  EXPECT_FALSE(one->ci95_low.has_value());
}

TEST(PairedReturns, UnequalOrEmptyIsAnError) {
  auto r = paired_return_difference(std::vector<double>{1, 2}, std::vector<double>{1});
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error(), "paired returns: 2 against 1 episodes");
  EXPECT_FALSE(paired_return_difference(std::vector<double>{}, std::vector<double>{}));
}

TEST(McNemar, ExactTwoSidedByHand) {
  EXPECT_DOUBLE_EQ(mcnemar_exact_p(0, 0), 1.0);
  EXPECT_NEAR(mcnemar_exact_p(3, 0), 2.0 / 8.0, 1e-12);            // 2 C(3,0) / 2^3
  EXPECT_NEAR(mcnemar_exact_p(1, 5), 2.0 * 7.0 / 64.0, 1e-12);     // 2 (C(6,0) + C(6,1)) / 2^6
  EXPECT_NEAR(mcnemar_exact_p(8, 2), 2.0 * 56.0 / 1024.0, 1e-12);  // 2 (1 + 10 + 45) / 2^10
  EXPECT_DOUBLE_EQ(mcnemar_exact_p(2, 2), 1.0);
  EXPECT_NEAR(mcnemar_exact_p(3, 4), 1.0, 1e-12);  // 2 P(X <= 3), X ~ B(7, 1/2) = 1
  // Far beyond where 0.5^n underflows: tiny, never NaN.
  const double p = mcnemar_exact_p(5000, 4000);
  EXPECT_TRUE(std::isfinite(p));
  EXPECT_GT(p, 0.0);
  EXPECT_LT(p, 1e-20);
  EXPECT_NEAR(mcnemar_exact_p(5000, 5000), 1.0, 1e-12);
}

TEST(McNemar, CountsOnlyTheDiscordantEpisodes) {
  const std::vector<bool> a = {true, true, false, true, false, true};
  const std::vector<bool> b = {true, false, false, false, true, false};
  auto m = mcnemar_exact(a, b);
  ASSERT_TRUE(m) << m.error();
  EXPECT_EQ(m->a_only, 3);
  EXPECT_EQ(m->b_only, 1);
  EXPECT_NEAR(m->p, 2.0 * 5.0 / 16.0, 1e-12);  // 2 (C(4,0) + C(4,1)) / 2^4
  // Differences 0, 1, 0, 1, -1, 1: mean 1/3, sample variance (4 - 6/9) / 5 = 2/3, df 5.
  EXPECT_DOUBLE_EQ(m->rate_difference, 2.0 / 6.0);
  const double half = 2.570581836 * std::sqrt(2.0 / 3.0 / 6.0);
  ASSERT_TRUE(m->ci95_low && m->ci95_high);
  EXPECT_NEAR(*m->ci95_low, 1.0 / 3.0 - half, 1e-8);
  EXPECT_NEAR(*m->ci95_high, 1.0 / 3.0 + half, 1e-8);
  EXPECT_FALSE(mcnemar_exact(a, std::vector<bool>{true}));
}

TEST(StudentT, TwoSidedPMatchesTheClosedForms) {
  // df 1 is Cauchy: P(|T| >= t) = 1 - 2 atan(t) / pi; df 2: 1 - t / sqrt(2 + t^2).
  for (double t : {0.0, 0.3, 1.0, 2.5, 12.706204736, 100.0}) {
    EXPECT_NEAR(student_t_two_sided_p(t, 1), 1.0 - 2.0 * std::atan(t) / std::numbers::pi, 1e-12)
        << t;
    EXPECT_NEAR(student_t_two_sided_p(-t, 2), 1.0 - t / std::sqrt(2.0 + t * t), 1e-12) << t;
  }
  // The quantiles' tail: t(0.975, df) has two-sided p 0.05.
  for (double df : {3.0, 10.0, 999.0})
    EXPECT_NEAR(student_t_two_sided_p(student_t_quantile(0.975, df), df), 0.05, 1e-10) << df;
  EXPECT_EQ(student_t_two_sided_p(std::numeric_limits<double>::infinity(), 5), 0.0);
  EXPECT_EQ(student_t_two_sided_p(std::nan(""), 5), 1.0);
}

TEST(PairedReturns, PValueByHand) {
  // Differences 1, 2, 3: mean 2, sd 1, t = 2 sqrt(3), df 2: p = 1 - t / sqrt(2 + t^2).
  auto d = paired_return_difference(std::vector<double>{1, 2, 3}, std::vector<double>{0, 0, 0});
  ASSERT_TRUE(d && d->p);
  const double t = 2.0 * std::sqrt(3.0);
  EXPECT_NEAR(*d->p, 1.0 - t / std::sqrt(2.0 + t * t), 1e-12);  // 0.0742
  // No spread: p 0 with a difference, 1 without; one episode: no p.
  EXPECT_EQ(*paired_return_difference(std::vector<double>{5, 6}, std::vector<double>{4, 5})->p,
            0.0);
  EXPECT_EQ(*paired_return_difference(std::vector<double>{5, 6}, std::vector<double>{5, 6})->p,
            1.0);
  EXPECT_FALSE(paired_return_difference(std::vector<double>{1}, std::vector<double>{0})->p);
}

TEST(PairedReturns, NanOrInfiniteReturnsAreRefused) {
  const double nan = std::nan(""), inf = std::numeric_limits<double>::infinity();
  auto r = paired_return_difference(std::vector<double>{1, nan}, std::vector<double>{1, 2});
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error(), "paired returns: episode 1's return is not a finite number");
  EXPECT_FALSE(paired_return_difference(std::vector<double>{1, 2}, std::vector<double>{-inf, 2}));
  // Huge but finite returns still give a finite interval (two passes, no overflow of squares).
  auto big = paired_return_difference(std::vector<double>{1e150, 1e150 + 2e134},
                                      std::vector<double>{0, 0});
  ASSERT_TRUE(big);
  EXPECT_TRUE(std::isfinite(*big->ci95_low) && std::isfinite(*big->ci95_high));
}

TEST(McNemar, MatchesPascalsTriangleForEveryCountUpTo40) {
  // Binomial(n, 1/2) tails from exact integer rows of Pascal's triangle (n <= 40 fits in 64 bits).
  std::vector<std::uint64_t> row = {1};
  for (int n = 1; n <= 40; ++n) {
    std::vector<std::uint64_t> next(n + 1, 1);
    for (int i = 1; i < n; ++i) next[i] = row[i - 1] + row[i];
    row = next;
    for (int a = 0; a <= n; ++a) {
      const int k = std::min(a, n - a);
      std::uint64_t tail = 0;
      for (int i = 0; i <= k; ++i) tail += row[i];
      const double expected = std::min(1.0, 2.0 * static_cast<double>(tail) / std::ldexp(1.0, n));
      EXPECT_NEAR(mcnemar_exact_p(a, n - a), expected, 1e-12 * std::max(expected, 1e-300))
          << a << " against " << n - a;
    }
  }
}

std::vector<EpisodeRecord> records(const std::string& outcomes, std::vector<double> returns,
                                   std::uint64_t seed0 = 100) {
  std::vector<EpisodeRecord> out;
  for (std::size_t i = 0; i < outcomes.size(); ++i) {
    const Outcome o = outcomes[i] == 'G'   ? Outcome::kGoal
                      : outcomes[i] == 'L' ? Outcome::kLostBall
                      : outcomes[i] == 'K' ? Outcome::kKickFailure
                                           : Outcome::kMiss;
    out.push_back({static_cast<int>(i), seed0 + i, o, returns[i], 1.5, 10});
  }
  return out;
}

TEST(PairedComparison, GoalsLostBallsAndReturnsOnTheSameEpisodes) {
  // Goals: a only at 0, 3; b only at 1. Lost balls: a only at 2; b only at 0, 4, 5.
  const auto a = records("GMLGKM", {4, -1, -5, 4, -5, -1});
  const auto b = records("LGMKLL", {-5, 4, -1, -5, -5, -5});
  auto c = paired_comparison("learned", a, "pointing", b);
  ASSERT_TRUE(c) << c.error();
  EXPECT_EQ(c->goals.a_only, 2);
  EXPECT_EQ(c->goals.b_only, 1);
  EXPECT_NEAR(c->goals.p, 1.0, 1e-12);
  EXPECT_EQ(c->lost_balls.a_only, 1);
  EXPECT_EQ(c->lost_balls.b_only, 3);
  EXPECT_NEAR(c->lost_balls.p, 2.0 * 5.0 / 16.0, 1e-12);
  EXPECT_DOUBLE_EQ(c->return_difference.mean, (9 - 5 - 4 + 9 + 0 + 4) / 6.0);
  const auto j = paired_comparison_to_json(c.value(), a, b);
  EXPECT_EQ(j["a"], "learned");
  EXPECT_EQ(j["episodes"], 6);
  EXPECT_EQ(j["goals"]["a"], 2);
  EXPECT_EQ(j["goals"]["b"], 1);
  EXPECT_EQ(j["lost_balls"]["a"], 1);
  EXPECT_EQ(j["lost_balls"]["b"], 3);
  EXPECT_EQ(j["lost_balls"]["b_only"], 3);
  EXPECT_EQ(j["return_difference"]["test"], "paired t");
  EXPECT_TRUE(j["return_difference"]["p"].is_number());
  EXPECT_EQ(j["return_difference"]["ci95"].size(), 2u);
  EXPECT_DOUBLE_EQ(j["goals"]["rate_difference"].get<double>(), 1.0 / 6.0);
  EXPECT_DOUBLE_EQ(j["lost_balls"]["rate_difference"].get<double>(), -2.0 / 6.0);
  EXPECT_EQ(j["lost_balls"]["ci95"].size(), 2u);
}

TEST(PairedComparison, RefusesRunsThatAreNotTheSameEpisodes) {
  const auto a = records("GMG", {4, -1, 4});
  auto shorter = paired_comparison("a", a, "b", records("GM", {4, -1}));
  ASSERT_FALSE(shorter);
  EXPECT_EQ(shorter.error(),
            "a against b: not the same episodes (3 against 2), refused for pairing");
  auto other_seeds = paired_comparison("a", a, "b", records("GMG", {4, -1, 4}, 101));
  ASSERT_FALSE(other_seeds);
  EXPECT_EQ(other_seeds.error(),
            "a against b: episode 0 is not the same episode (index 0 seed 100 against index 0 "
            "seed 101), refused for pairing");
  auto shuffled = records("GMG", {4, -1, 4});
  std::swap(shuffled[1], shuffled[2]);
  auto s = paired_comparison("a", a, "b", shuffled);
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().find("episode 1 is not the same episode (index 1 seed 101 against index 2 "
                           "seed 102)"),
            std::string::npos)
      << s.error();
  auto nan = records("GMG", {4, std::nan(""), 4});
  auto n = paired_comparison("a", a, "b", nan);
  ASSERT_FALSE(n);
  EXPECT_EQ(n.error(), "a against b: paired returns: episode 1's return is not a finite number");
  EXPECT_FALSE(paired_comparison("a", {}, "b", {}));
}

TEST(EpisodeRecords, ColumnsOfOneLengthWithOneLetterAnOutcome) {
  auto r = records("GMLK", {4, -1, -5, -5});
  r.push_back({4, 104, Outcome::kTimeLimit, -2, 30.0, 300});
  const auto j = episode_records_to_json(r);
  EXPECT_EQ(j["outcome"], "GMLKT");
  for (const char* column :
       {"index", "seed", "goal", "lost_ball", "return", "duration_s", "decisions"})
    EXPECT_EQ(j[column].size(), 5u) << column;
  EXPECT_EQ(j["goal"], nlohmann::json({1, 0, 0, 0, 0}));
  EXPECT_EQ(j["lost_ball"], nlohmann::json({0, 0, 1, 0, 0}));
  EXPECT_EQ(j["seed"][4], 104u);
  EXPECT_EQ(j["decisions"][4], 300);
}

}  // namespace
}  // namespace activesense
