// The ball gate's rule over one particle's three modes (estimation/ball_modes.hpp, gated_d2): a
// mode's distance counts only from its share kGateMinModeShare up, the nearest counted mode
// decides, and a particle with no counted mode rejects the detection. Each line of the rule has a
// case that fails without it (the at-rest mode's line included, which no episode-level test
// caught: dropping it changed 300 opponent episodes by a goal or two and a lost ball). The modes
// are named at the call (PerBallMode), so that a call cannot swap two of them unnoticed.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "estimation/ball_modes.hpp"

namespace activesense {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
const double kJustBelow = std::nextafter(kGateMinModeShare, 0.0);

TEST(BallGate, TheNearestModeTheParticleBelievesInDecides) {
  // {shares}, {distances}, each in the order rolling, kicked, at rest
  EXPECT_EQ(gated_d2({0.3, 0.3, 0.4}, {9.0, 4.0, 1.0}), 1.0);  // at rest nearest
  EXPECT_EQ(gated_d2({0.3, 0.3, 0.4}, {9.0, 1.0, 4.0}), 1.0);  // kicked nearest
  EXPECT_EQ(gated_d2({0.3, 0.3, 0.4}, {1.0, 9.0, 4.0}), 1.0);  // rolling nearest
}

TEST(BallGate, EachModeCountsFromItsShareOfOneInAThousand) {
  EXPECT_EQ(kGateMinModeShare, 1e-3);
  // The mode under test is the nearest by far; the others hold the rest of the share.
  const double rest = 1.0 - kGateMinModeShare;
  EXPECT_EQ(gated_d2({kGateMinModeShare, rest / 2, rest / 2}, {0.5, 30.0, 40.0}), 0.5);
  EXPECT_EQ(gated_d2({rest / 2, kGateMinModeShare, rest / 2}, {30.0, 0.5, 40.0}), 0.5);
  EXPECT_EQ(gated_d2({rest / 2, rest / 2, kGateMinModeShare}, {30.0, 40.0, 0.5}), 0.5);
  // Just below the share the mode is left out, however well it explains the detection.
  EXPECT_EQ(gated_d2({kJustBelow, rest / 2, rest / 2}, {0.5, 30.0, 40.0}), 30.0);
  EXPECT_EQ(gated_d2({rest / 2, kJustBelow, rest / 2}, {30.0, 0.5, 40.0}), 30.0);
  EXPECT_EQ(gated_d2({rest / 2, rest / 2, kJustBelow}, {30.0, 40.0, 0.5}), 30.0);
}

TEST(BallGate, AParticleSureOfOneModeGatesOnThatModeAlone) {
  // A ball believed lying still: the rolling and kicked modes' wide covariances would explain a
  // detection far off; only the at-rest mode's distance is read.
  EXPECT_EQ(gated_d2({0.0, 0.0, 1.0}, {0.1, 0.2, 250.0}), 250.0);
  EXPECT_EQ(gated_d2({1.0, 0.0, 0.0}, {250.0, 0.1, 0.2}), 250.0);
  EXPECT_EQ(gated_d2({0.0, 1.0, 0.0}, {0.1, 250.0, 0.2}), 250.0);
}

TEST(BallGate, NoModeBelievedInRejectsTheDetection) {
  EXPECT_EQ(gated_d2({0.0, 0.0, 0.0}, {0.1, 0.1, 0.1}), kInf);
  EXPECT_EQ(gated_d2({kJustBelow, kJustBelow, kJustBelow}, {0.1, 0.1, 0.1}), kInf);
}

}  // namespace
}  // namespace activesense
