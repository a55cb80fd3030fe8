// atan2_near_axis against libm's atan2: within a few ulps where it uses its series, equal to
// libm everywhere else (the other quadrants, the axes, zeros, infinities, NaN).
#include "geometry/geometry.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "random/rng.hpp"

namespace activesense {
namespace {

// |a - b| in units of b's last place.
double ulps(double a, double b) {
  return std::abs(a - b) / (std::nextafter(std::abs(b), INFINITY) - std::abs(b));
}

TEST(Atan2NearAxis, WithinTwoUlpsOfLibmNearThePositiveXAxis) {
  Rng rng(18);
  double worst = 0.0;
  for (int k = 0; k < 200000; ++k) {
    const double x = std::ldexp(1.0 + rng.uniform(), static_cast<int>(rng.below(40)) - 20);
    const double y = rng.uniform(-0.25, 0.25) * x;
    const double got = atan2_near_axis(y, x), want = std::atan2(y, x);
    if (want != 0.0) worst = std::max(worst, ulps(got, want));
    ASSERT_EQ(std::signbit(got), std::signbit(want)) << y << " " << x;
  }
  EXPECT_LE(worst, 2.0);
  // The edges of the series' range and tiny angles (where t³ underflows against t).
  for (const double y : {0.25, -0.25, 1e-300, -1e-300, 1e-8, 0.2499999999999999})
    EXPECT_LE(ulps(atan2_near_axis(y, 1.0), std::atan2(y, 1.0)), 2.0) << y;
  EXPECT_EQ(atan2_near_axis(0.0, 1.0), 0.0);
  EXPECT_TRUE(std::signbit(atan2_near_axis(-0.0, 1.0)));
}

TEST(Atan2NearAxis, IsLibmsAtan2OutsideItsRange) {
  constexpr double inf = std::numeric_limits<double>::infinity();
  const double cases[][2] = {{1.0, 1.0},  {0.26, 1.0},  {1.0, -1.0}, {-1.0, -1.0},
                             {0.0, -1.0}, {-0.0, -1.0}, {1.0, 0.0},  {0.0, 0.0},
                             {1.0, inf},  {inf, inf},   {-inf, 1.0}, {3.0, -1e-300}};
  for (const auto& c : cases) EXPECT_EQ(atan2_near_axis(c[0], c[1]), std::atan2(c[0], c[1]));
  EXPECT_TRUE(std::isnan(atan2_near_axis(NAN, 1.0)));
  EXPECT_TRUE(std::isnan(atan2_near_axis(0.1, NAN)));
}

}  // namespace
}  // namespace activesense
