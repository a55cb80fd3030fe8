// Sensing policies behind one small interface: each decision (every 0.5 s) maps the augmented state
// to one of the nine sensing actions. The hand-tuned strategies of the paper (panning, pointing),
// the trivial ones (random, always-ball) and the learned linear-Q policy with ε-greedy exploration.
// A policy may keep per-episode state (a panning sweep); clone() gives each thread its own copy.
#pragma once

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "policy/augmented_state.hpp"
#include "policy/basis.hpp"
#include "random/rng.hpp"

namespace activesense {

// The entropies (nats) an estimator predicts it would have after one decision of each action.
struct EntropyPrediction {
  double robot = 0.0;
  double ball = 0.0;
  double goal_bearing = 0.0;
};
using EntropyPredictions = std::array<EntropyPrediction, kSensingActionCount>;

class SensingPolicy {
 public:
  virtual ~SensingPolicy() = default;
  virtual std::string name() const = 0;
  virtual void begin_episode() {}
  // A policy that ranks actions by predicted uncertainty says so; its caller then hands it the
  // predictions (from the filter, or a robot's own estimator) before every choose().
  virtual bool wants_entropy_predictions() const { return false; }
  virtual void set_entropy_predictions(const EntropyPredictions&) {}
  virtual SensingAction choose(const AugmentedState& state, Rng& rng) = 0;
  virtual std::unique_ptr<SensingPolicy> clone() const = 0;
};

std::unique_ptr<SensingPolicy> make_random_policy();
std::unique_ptr<SensingPolicy> make_always_policy(SensingAction action);
// A diagnostic, not a strategy of the paper: `inner`, except that within `within_cm` of the
// estimated ball it looks at the ball (the hand-tuned baselines' rule). It tells how much of a
// learned policy's result comes from what it does near the ball.
std::unique_ptr<SensingPolicy> make_ball_near_policy(std::unique_ptr<SensingPolicy> inner,
                                                     double within_cm);
// A diagnostic of the opponent scenario: `inner`, except that while o_d (the opponent seen near
// the ball) is under `within_cm` it looks at the ball — what the paper's adapted policy learned
// ("always look at the ball when it knows that an opponent is near"). It tells what that rule is
// worth in this world.
std::unique_ptr<SensingPolicy> make_opponent_near_policy(std::unique_ptr<SensingPolicy> inner,
                                                         double within_cm);

struct ThresholdParams {
  double goal_bearing_entropy_threshold = 1.0;  // nats; tuned by a sweep
  double always_ball_within_cm = 30.0;
  double pan_limit_rad = 1.5358897;  // landmarks beyond the pan range are not "in view"
};
// Panning: look at the ball; when H_θg exceeds the threshold, sweep the head over all landmarks in
// pan range, one per decision, from the side nearest the current pan.
std::unique_ptr<SensingPolicy> make_panning_policy(const ThresholdParams& params);
// Pointing: look at the ball; when H_θg exceeds the threshold, look at the landmark closest in
// angle, alternating with the second closest.
std::unique_ptr<SensingPolicy> make_pointing_policy(const ThresholdParams& params);

// The classic greedy active sensing the paper argues against (its section II): the action with the
// largest predicted one-step reduction of w_r·H_r + w_b·H_b + w_θg·H_θg (ties to the lowest
// action). The weights are tuned by a sweep like the thresholds.
struct GreedyParams {
  double robot_weight = 1.0;
  double ball_weight = 1.0;
  double goal_bearing_weight = 1.0;
};
std::unique_ptr<SensingPolicy> make_greedy_entropy_policy(const GreedyParams& params);

struct LinearPolicyData {
  Basis basis;
  std::vector<double> weights;
  double epsilon = 0.0;  // probability of a uniformly random action
};
// argmax_a φ(s, a)·w with ties to the lowest action index; ε-greedy when epsilon > 0.
std::unique_ptr<SensingPolicy> make_linear_policy(LinearPolicyData data);
SensingAction greedy_action(const Basis& basis, const std::vector<double>& weights,
                            const AugmentedState& s);

}  // namespace activesense
