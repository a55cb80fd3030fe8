// Paired statistics against values computed by hand (and t quantiles from the tables).
#include "evaluation/paired.hpp"

#include <gtest/gtest.h>

#include <cmath>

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
  auto m = mcnemar_on_goals(a, b);
  ASSERT_TRUE(m) << m.error();
  EXPECT_EQ(m->a_only, 3);
  EXPECT_EQ(m->b_only, 1);
  EXPECT_NEAR(m->p, 2.0 * 5.0 / 16.0, 1e-12);  // 2 (C(4,0) + C(4,1)) / 2^4
  EXPECT_FALSE(mcnemar_on_goals(a, std::vector<bool>{true}));
}

}  // namespace
}  // namespace activesense
