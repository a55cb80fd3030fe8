// The paper's trade-off exists in the simulator, on 500 episodes with the same seeds for every
// policy: always-ball loses the ball least; never looking at the ball loses it in most episodes;
// pointing with a reasonable threshold scores more goals than always-ball. Each claim must hold by
// about three standard errors, so that a pass is not luck. It does not make every claim proof
// against reseeding: "pointing loses more balls than always-ball" held by 3.2 / 2.7 / 5.4 / 3.4
// standard errors on episode seeds 2024 / 3031 / 4047 / 5059 (a reviewer's run at 7121706; at
// c7ec061 4.2 / 2.1 / 3.2 / 3.0), so at 500 episodes that one is marginal on some seeds. Every
// policy plays the same episode seeds, so a comparison's standard error is that of the per-episode
// paired differences (common random numbers make it far smaller than two independent samples').
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <iostream>
#include <thread>
#include <utility>
#include <vector>

#include "config/experiment_config.hpp"
#include "episode/batch.hpp"

namespace activesense {
namespace {

constexpr double kStandardErrors = 3.0;

struct Estimate {
  double mean = 0.0;
  double standard_error = 0.0;
};

// The mean of x_i − y_i over episodes paired by seed, and its standard error s_d / √n.
Estimate paired_difference(const std::vector<EpisodeResult>& x, const std::vector<EpisodeResult>& y,
                           const std::function<double(const EpisodeResult&)>& measure) {
  const std::size_t n = x.size();
  double sum = 0.0, sum_sq = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double d = measure(x[i]) - measure(y[i]);
    sum += d;
    sum_sq += d * d;
  }
  const double mean = sum / static_cast<double>(n);
  const double variance =
      std::max(0.0, (sum_sq - static_cast<double>(n) * mean * mean) / static_cast<double>(n - 1));
  return {mean, std::sqrt(variance / static_cast<double>(n))};
}

// A proportion and its binomial standard error √(p(1 − p)/n).
Estimate proportion(const std::vector<EpisodeResult>& x,
                    const std::function<double(const EpisodeResult&)>& measure) {
  double sum = 0.0;
  for (const auto& r : x) sum += measure(r);
  const double p = sum / static_cast<double>(x.size());
  return {p, std::sqrt(p * (1.0 - p) / static_cast<double>(x.size()))};
}

double lost(const EpisodeResult& r) { return r.outcome == Outcome::kLostBall ? 1.0 : 0.0; }
double goal(const EpisodeResult& r) { return r.outcome == Outcome::kGoal ? 1.0 : 0.0; }

TEST(TradeOff, ExistsOn500EpisodesByThreeStandardErrors) {
  const ExperimentConfig c;
  const int n = 500, threads = std::max(1u, std::thread::hardware_concurrency());
  const auto run = [&](const SensingPolicy& p) {
    return run_episodes(c.episode, p, 2024, 0, n, threads).value();
  };
  const auto ball = run(*make_always_policy(SensingAction::kLookAtBall));
  const auto never = run(*make_always_policy(SensingAction::kLookAtTargetGoal));
  const auto pointing = run(*make_pointing_policy(ThresholdParams{1.0}));
  const auto panning = run(*make_panning_policy(ThresholdParams{1.0}));
  const auto random = run(*make_random_policy());
  for (const auto* other : {&never, &pointing, &panning, &random}) {
    ASSERT_EQ(other->size(), ball.size());
    for (std::size_t i = 0; i < ball.size(); ++i) ASSERT_EQ((*other)[i].seed, ball[i].seed) << i;
  }

  const std::pair<const char*, const std::vector<EpisodeResult>*> others[] = {
      {"never", &never}, {"pointing", &pointing}, {"panning", &panning}, {"random", &random}};
  for (const auto& [name, other] : others) {
    const Estimate d = paired_difference(*other, ball, lost);
    EXPECT_GT(d.mean, kStandardErrors * d.standard_error)
        << name << " loses the ball more often than always-ball by " << d.mean << " per episode, "
        << "standard error " << d.standard_error;
  }

  const Estimate never_lost = proportion(never, lost);
  EXPECT_GT(never_lost.mean - 0.5, kStandardErrors * never_lost.standard_error)
      << "never looking at the ball loses it in " << never_lost.mean
      << " of the episodes, standard error " << never_lost.standard_error;

  const Estimate more_goals = paired_difference(pointing, ball, goal);
  // Reported on a pass too, so that a change of the filter or the world shows its margins.
  for (const auto& [name, other] : others) {
    const Estimate d = paired_difference(*other, ball, lost);
    std::cout << name << " - always-ball, lost per episode: " << d.mean << " (se "
              << d.standard_error << ")\n";
  }
  std::cout << "never looking at the ball: lost in " << never_lost.mean << " (se "
            << never_lost.standard_error << "); pointing - always-ball, goals per episode: "
            << more_goals.mean << " (se " << more_goals.standard_error << ")\n";
  EXPECT_GT(more_goals.mean, kStandardErrors * more_goals.standard_error)
      << "pointing scores more than always-ball by " << more_goals.mean << " goals per episode, "
      << "standard error " << more_goals.standard_error;
}

}  // namespace
}  // namespace activesense
