// The RNG pinned to outputs published for the reference implementations of Blackman & Vigna
// (https://prng.di.unimi.it: xoshiro256starstar.c, splitmix64.c), not to values this code printed:
// every episode, and so every result in docs/results.md, depends on these bits.
// The vectors are the ones the Rust rand_xoshiro crate checks against that reference C code
// (github.com/rust-random/rngs, rand_xoshiro/src/xoshiro256starstar.rs and splitmix64.rs, tests
// `reference`), and splitmix64 from seed 1234567 as listed by Rosetta Code's "Pseudo-random
// numbers/Splitmix64" task. All were re-derived by an independent transcription of the algorithms
// before being pinned here.
#include "random/rng.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <vector>

namespace activesense {
namespace {

// rand_xoshiro, xoshiro256starstar.rs: the first ten outputs from the state {1, 2, 3, 4}.
constexpr std::array<std::uint64_t, 10> kXoshiroFrom1234 = {11520ULL,
                                                            0ULL,
                                                            1509978240ULL,
                                                            1215971899390074240ULL,
                                                            1216172134540287360ULL,
                                                            607988272756665600ULL,
                                                            16172922978634559625ULL,
                                                            8476171486693032832ULL,
                                                            10595114339597558777ULL,
                                                            2904607092377533576ULL};

// rand_xoshiro, splitmix64.rs: the first outputs from the seed 1477776061723855037.
constexpr std::uint64_t kSplitmixSeed = 1477776061723855037ULL;
constexpr std::array<std::uint64_t, 6> kSplitmixFromSeed = {
    1985237415132408290ULL, 2979275885539914483ULL,  13511426838097143398ULL,
    8488337342461049707ULL, 15141737807933549159ULL, 17093170987380407015ULL};

TEST(Xoshiro256StarStar, ReproducesTheReferenceOutputsFromState1234) {
  Rng rng = Rng::from_state({1, 2, 3, 4});
  for (std::size_t i = 0; i < kXoshiroFrom1234.size(); ++i)
    EXPECT_EQ(rng.next_u64(), kXoshiroFrom1234[i]) << "output " << i;
}

TEST(Splitmix64, ReproducesTheReferenceOutputs) {
  std::uint64_t state = kSplitmixSeed;
  for (std::size_t i = 0; i < kSplitmixFromSeed.size(); ++i)
    EXPECT_EQ(splitmix64(state), kSplitmixFromSeed[i]) << "output " << i;

  // Rosetta Code, "Pseudo-random numbers/Splitmix64": the first five from 1234567.
  const std::array<std::uint64_t, 5> from_1234567 = {6457827717110365317ULL, 3203168211198807973ULL,
                                                     9817491932198370423ULL, 4593380528125082431ULL,
                                                     16408922859458223821ULL};
  state = 1234567;
  for (std::size_t i = 0; i < from_1234567.size(); ++i)
    EXPECT_EQ(splitmix64(state), from_1234567[i]) << "output " << i;
}

TEST(Rng, SeedsItsStateWithTheFirstFourSplitmix64Outputs) {
  // Vigna's recommended seeding: the state is splitmix64's first four outputs from the seed, so a
  // seeded Rng is the reference generator started from the published splitmix64 values.
  Rng seeded(kSplitmixSeed);
  Rng reference = Rng::from_state(
      {kSplitmixFromSeed[0], kSplitmixFromSeed[1], kSplitmixFromSeed[2], kSplitmixFromSeed[3]});
  for (int i = 0; i < 1000; ++i) ASSERT_EQ(seeded.next_u64(), reference.next_u64()) << i;
}

TEST(Rng, UniformIsTheTop53BitsOfEachOutput) {
  // (x >> 11) · 2⁻⁵³, the conversion recommended beside the reference code; from {1, 2, 3, 4}
  // the first output 11520 gives 5 · 2⁻⁵³ and the second, 0, gives exactly 0.
  Rng rng = Rng::from_state({1, 2, 3, 4});
  for (std::size_t i = 0; i < kXoshiroFrom1234.size(); ++i)
    EXPECT_EQ(rng.uniform(), static_cast<double>(kXoshiroFrom1234[i] >> 11) * 0x1.0p-53) << i;
  Rng again = Rng::from_state({1, 2, 3, 4});
  EXPECT_EQ(again.uniform(), 5.0 * 0x1.0p-53);
  EXPECT_EQ(again.uniform(), 0.0);
}

TEST(Rng, BelowIsTheHighWordOfOutputTimesN) {
  // Multiply-high without rejection: floor(x · n / 2⁶⁴), from the published outputs.
  Rng rng = Rng::from_state({1, 2, 3, 4});
  const std::array<std::uint32_t, 10> below_1000 = {0, 0, 0, 65, 65, 32, 876, 459, 574, 157};
  for (std::size_t i = 0; i < below_1000.size(); ++i)
    EXPECT_EQ(rng.below(1000), below_1000[i]) << i;
}

TEST(Rng, NormalIsTheZigguratOverTheOutputs) {
  // No reference publishes normal draws for this generator; what is pinned is the documented
  // method (Marsaglia & Tsang 2000) on the published outputs: the low byte picks the strip, bit 8
  // the sign, the top 53 bits j the point j · x[i] · 2⁻⁵³. From {1, 2, 3, 4}: 11520 is strip 0,
  // negative, j = 5; 0 is strip 0, +0; 1509978240 strip 128, positive, j = 737294;
  // 1215971899390074240 strip 128, negative, j = 593736278999059 (all inside the next strip).
  const auto& z = ziggurat::kTables;
  Rng rng = Rng::from_state({1, 2, 3, 4});
  EXPECT_EQ(rng.normal(), -(5.0 * z.scale[0]));
  const double second = rng.normal();
  EXPECT_EQ(second, 0.0);
  EXPECT_FALSE(std::signbit(second));
  EXPECT_EQ(rng.normal(), 737294.0 * z.scale[128]);
  EXPECT_EQ(rng.normal(), -(593736278999059.0 * z.scale[128]));
  EXPECT_EQ(rng.normal(2.0, 3.0), 2.0 + 3.0 * -(593834050068499.0 * z.scale[128]));
}

TEST(Ziggurat, StripsHaveEqualAreaAndLieOnTheDensity) {
  // The method is exact only if every strip has the same area v and the strips' corners are on
  // f(x) = exp(-x²/2): checked against libm and erfc, independently of the compile-time
  // arithmetic that built the tables.
  const auto& z = ziggurat::kTables;
  const int n = ziggurat::kLayers;
  const double tail = std::sqrt(std::numbers::pi / 2.0) * std::erfc(ziggurat::kR / std::sqrt(2.0));
  const double fr = std::exp(-0.5 * ziggurat::kR * ziggurat::kR);
  EXPECT_NEAR(z.area, ziggurat::kR * fr + tail, 1e-15);
  EXPECT_NEAR(z.area, 0.00492867323399, 5e-14);  // the paper's v for 256 strips, 12 digits
  EXPECT_DOUBLE_EQ(z.x[0] * z.f[0], z.area);     // the base strip with its tail
  for (int i = 1; i < n - 1; ++i) {
    EXPECT_GT(z.x[i], z.x[i + 1]) << i;
    EXPECT_NEAR(z.x[i] * (z.f[i + 1] - z.f[i]) / z.area, 1.0, 1e-12) << i;
  }
  for (int i = 1; i < n; ++i)
    EXPECT_NEAR(z.f[i] / std::exp(-0.5 * z.x[i] * z.x[i]), 1.0, 1e-14) << i;
  // r closes the ziggurat: the top strip, up to f(0) = 1, has the same area as the others.
  EXPECT_NEAR(z.top_strip_area / z.area, 1.0, 1e-11);
  EXPECT_EQ(z.x[n], 0.0);
  EXPECT_EQ(z.f[n], 1.0);
}

// The standard normal's distribution function.
double normal_cdf(double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); }

TEST(Rng, NormalHasTheStandardNormalsMomentsTailsAndShape) {
  // A fixed seed, so this is a fixed check; every bound is at about 5 standard errors (or a
  // 1e-4 quantile), far from what a wrong strip, a missing tail or a lost sign would give.
  constexpr int kDraws = 1 << 20;
  Rng rng(20261224);
  std::vector<double> z(kDraws);
  double sum = 0.0, sum2 = 0.0, sum4 = 0.0;
  int beyond3 = 0, beyond4 = 0, positive = 0;
  for (double& v : z) {
    v = rng.normal();
    sum += v;
    sum2 += v * v;
    sum4 += v * v * v * v;
    beyond3 += std::abs(v) > 3.0;
    beyond4 += std::abs(v) > 4.0;
    positive += v > 0.0;
  }
  const double n = kDraws;
  EXPECT_NEAR(sum / n, 0.0, 5.0 / std::sqrt(n));
  EXPECT_NEAR(sum2 / n, 1.0, 5.0 * std::sqrt(2.0 / n));
  EXPECT_NEAR(sum4 / n, 3.0, 5.0 * std::sqrt(96.0 / n));  // E z⁴ = 3, Var z⁴ = 105 − 9
  EXPECT_NEAR(positive / n, 0.5, 5.0 * std::sqrt(0.25 / n));
  const auto near_binomial = [&](int count, double p) {
    EXPECT_NEAR(count, n * p, 5.0 * std::sqrt(n * p * (1.0 - p))) << "p = " << p;
  };
  near_binomial(beyond3, 2.0 * normal_cdf(-3.0));  // 0.0027
  near_binomial(beyond4, 2.0 * normal_cdf(-4.0));  // 6.3e-5: the tail beyond r = 3.65 is drawn
  // Kolmogorov–Smirnov against Φ: √n D below 1.95 (p ≈ 0.001 for a true normal).
  std::sort(z.begin(), z.end());
  double d = 0.0;
  for (int i = 0; i < kDraws; ++i) {
    const double cdf = normal_cdf(z[i]);
    d = std::max({d, cdf - i / n, (i + 1) / n - cdf});
  }
  EXPECT_LT(std::sqrt(n) * d, 1.95);
  // χ² over 0.1-wide bins on [-4, 4] and the two tails: 81 degrees of freedom, below 130
  // (p ≈ 0.0006 for a true normal). Fine bins see a strip's shape that KS would average out.
  std::vector<double> edges = {-INFINITY};
  for (int k = -40; k <= 40; ++k) edges.push_back(k / 10.0);
  edges.push_back(INFINITY);
  double chi2 = 0.0;
  for (std::size_t b = 0; b + 1 < edges.size(); ++b) {
    const auto lo = std::lower_bound(z.begin(), z.end(), edges[b]);
    const auto hi = std::lower_bound(z.begin(), z.end(), edges[b + 1]);
    const double expected = n * (normal_cdf(edges[b + 1]) - normal_cdf(edges[b]));
    const double observed = static_cast<double>(hi - lo);
    chi2 += (observed - expected) * (observed - expected) / expected;
  }
  EXPECT_LT(chi2, 130.0);
}

TEST(DeriveSeed, IsSplitmix64OfTheSeedMixedWithIndexThenStream) {
  // derive_seed is this project's own composition, so it has no published values; these come
  // from an independent transcription of its definition in rng.hpp. A change here moves every
  // episode seed and so every published result, which is why it is pinned.
  EXPECT_EQ(derive_seed(1, 0, 0), 11017794631487379256ULL);
  EXPECT_EQ(derive_seed(1, 0, 1), 5694877989596328380ULL);
  EXPECT_EQ(derive_seed(1, 1, 0), 7736767380454778736ULL);
  EXPECT_EQ(derive_seed(2001, 999, 3), 3098830687023573535ULL);
}

}  // namespace
}  // namespace activesense
