// KickModelObserver against KickObserver: without approximations the frame-by-frame Gaussian sum
// is the closed-form reference (what makes its variants in bench/kick_trace --variants a measure
// of the approximations alone), and an approximation does change what it reads.
#include "support/kick_trial.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "random/rng.hpp"

namespace activesense {
namespace {

struct Readings {
  std::vector<KickReading> reference, model;
  std::vector<double> rolling_velocity_sd_cm_s;
};

// A ball at rest for 30 frames at (120, 30) cm, then kicked at 180 cm/s along x (kicked = false:
// it stays), seen in most frames with the world's noise at that range, read over frames 1-5.
Readings read(std::uint64_t seed, bool kicked, ModelApproximations a) {
  const FilterParams fp;
  const WorldParams wp;
  Rng rng(seed);
  KickObserver reference(fp, wp.frame_dt_s(), KickObserver::KickTime::kUnknown);
  KickModelObserver model(fp, wp, a);
  Eigen::Matrix2d R = Eigen::Matrix2d::Zero();
  R(0, 0) = wp.ball_range_variance_cm2 + wp.ball_range_variance_per_cm * 124.0;
  R(1, 1) = std::pow(124.0 * wp.ball_bearing_sd_rad, 2);
  Readings out;
  for (int after = -29; after <= 5; ++after) {
    const double x_cm = 120.0 + (kicked && after >= 1 ? 180.0 * after * wp.frame_dt_s() : 0.0);
    std::vector<Vec2> z;
    std::vector<Eigen::Matrix2d> Rs;
    if (rng.uniform(0.0, 1.0) < 0.7) {
      z.push_back(
          {x_cm + std::sqrt(R(0, 0)) * rng.normal(), 30.0 + std::sqrt(R(1, 1)) * rng.normal()});
      Rs.push_back(R);
      if (after <= 0)
        reference.at_rest(z[0], R);
      else
        reference.after_kick(after, z[0], R);
    }
    model.frame(after, true, !z.empty(), z, Rs);
    if (after >= 1) {
      out.reference.push_back(reference.reading(after));
      out.model.push_back(model.reading());
      out.rolling_velocity_sd_cm_s.push_back(model.rolling_velocity_sd_cm_s());
    }
  }
  return out;
}

TEST(KickModelObserver, WithoutApproximationsIsTheReference) {
  int seen = 0;
  for (std::uint64_t seed = 1; seed <= 40; ++seed) {
    for (const bool kicked : {false, true}) {
      const Readings r = read(seed, kicked, {});
      for (std::size_t k = 0; k < r.model.size(); ++k) {
        EXPECT_NEAR(r.model[k].kicked_probability, r.reference[k].kicked_probability, 1e-9)
            << "seed " << seed << " frame " << k + 1;
        EXPECT_NEAR((r.model[k].velocity_cm_s - r.reference[k].velocity_cm_s).norm(), 0.0, 1e-6)
            << "seed " << seed << " frame " << k + 1;
        EXPECT_EQ(r.model[k].seen, r.reference[k].seen);
        seen += r.model[k].seen;
      }
    }
  }
  EXPECT_GT(seen, 0);  // the comparison covered kicks that are read as seen
}

TEST(KickModelObserver, TheRollingModesVelocityStateIsAnApproximationThatReadsDifferently) {
  ModelApproximations a;
  a.process_noise = true;
  double largest_difference = 0.0;
  for (std::uint64_t seed = 1; seed <= 10; ++seed) {
    const Readings exact = read(seed, true, {}), noisy = read(seed, true, a);
    EXPECT_EQ(exact.rolling_velocity_sd_cm_s[0], 0.0);  // a ball at rest stays at rest
    EXPECT_GT(noisy.rolling_velocity_sd_cm_s[0], 1.0);
    for (std::size_t k = 0; k < exact.model.size(); ++k)
      largest_difference =
          std::max(largest_difference,
                   std::abs(exact.model[k].kicked_probability - noisy.model[k].kicked_probability));
  }
  EXPECT_GT(largest_difference, 0.01);
}

}  // namespace
}  // namespace activesense
