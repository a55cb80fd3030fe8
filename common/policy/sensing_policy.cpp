// The sensing policies; see sensing_policy.hpp.
#include "policy/sensing_policy.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

#include "policy/decision.hpp"

namespace activesense {
namespace {

class RandomPolicy final : public SensingPolicy {
 public:
  std::string name() const override { return "random"; }
  SensingAction choose(const AugmentedState&, Rng& rng) override {
    return action_at(static_cast<int>(rng.below(kSensingActionCount)));
  }
  std::unique_ptr<SensingPolicy> clone() const override {
    return std::make_unique<RandomPolicy>(*this);
  }
};

class AlwaysPolicy final : public SensingPolicy {
 public:
  explicit AlwaysPolicy(SensingAction a) : action_(a) {}
  std::string name() const override {
    return std::string("always-") + std::string(name_of(action_));
  }
  SensingAction choose(const AugmentedState&, Rng&) override { return action_; }
  std::unique_ptr<SensingPolicy> clone() const override {
    return std::make_unique<AlwaysPolicy>(*this);
  }

 private:
  SensingAction action_;
};

// Landmark actions (markers and goals) whose target pan lies inside the pan range.
std::vector<int> landmarks_in_view(const AugmentedState& s, double pan_limit) {
  std::vector<int> out;
  for (int a = 1; a < kSensingActionCount; ++a)
    if (std::abs(s.target_pan_rad[a]) <= pan_limit) out.push_back(a);
  return out;
}

class PanningPolicy final : public SensingPolicy {
 public:
  explicit PanningPolicy(ThresholdParams p) : p_(p) {}
  std::string name() const override { return "panning"; }
  void begin_episode() override { sweep_.clear(); }
  SensingAction choose(const AugmentedState& s, Rng&) override {
    if (s.ball_distance_cm < p_.always_ball_within_cm) {
      sweep_.clear();
      return SensingAction::kLookAtBall;
    }
    if (sweep_.empty() && s.goal_bearing_entropy > p_.goal_bearing_entropy_threshold) {
      sweep_ = landmarks_in_view(s, p_.pan_limit_rad);
      // Sweep from the side of the current pan to the other side. The list is consumed from the
      // back, so the landmark nearest the current side sorts last.
      const bool from_left = s.pan_rad > 0;
      std::sort(sweep_.begin(), sweep_.end(), [&](int a, int b) {
        return from_left ? s.target_pan_rad[a] < s.target_pan_rad[b]
                         : s.target_pan_rad[a] > s.target_pan_rad[b];
      });
    }
    if (!sweep_.empty()) {
      const int a = sweep_.back();
      sweep_.pop_back();
      return action_at(a);
    }
    return SensingAction::kLookAtBall;
  }
  std::unique_ptr<SensingPolicy> clone() const override {
    return std::make_unique<PanningPolicy>(*this);
  }

 private:
  ThresholdParams p_;
  std::vector<int> sweep_;
};

class PointingPolicy final : public SensingPolicy {
 public:
  explicit PointingPolicy(ThresholdParams p) : p_(p) {}
  std::string name() const override { return "pointing"; }
  void begin_episode() override { second_ = false; }
  SensingAction choose(const AugmentedState& s, Rng&) override {
    if (s.ball_distance_cm < p_.always_ball_within_cm ||
        s.goal_bearing_entropy <= p_.goal_bearing_entropy_threshold)
      return SensingAction::kLookAtBall;
    std::vector<int> in_view = landmarks_in_view(s, p_.pan_limit_rad);
    if (in_view.empty()) return SensingAction::kLookAtBall;
    std::sort(in_view.begin(), in_view.end(), [&](int a, int b) {
      const double da = std::abs(s.target_pan_rad[a]), db = std::abs(s.target_pan_rad[b]);
      return da != db ? da < db : a < b;
    });
    const bool use_second = second_ && in_view.size() > 1;
    second_ = !second_;
    return action_at(in_view[use_second ? 1 : 0]);
  }
  std::unique_ptr<SensingPolicy> clone() const override {
    return std::make_unique<PointingPolicy>(*this);
  }

 private:
  ThresholdParams p_;
  bool second_ = false;
};

class GreedyEntropyPolicy final : public SensingPolicy {
 public:
  explicit GreedyEntropyPolicy(const GreedyParams& p) : params_(p) {}
  std::string name() const override { return "greedy"; }
  bool wants_entropy_predictions() const override { return true; }
  void set_entropy_predictions(const EntropyPredictions& p) override {
    predictions_ = p;
    have_predictions_ = true;
  }
  SensingAction choose(const AugmentedState& s, Rng&) override {
    if (!have_predictions_) return SensingAction::kLookAtBall;
    have_predictions_ = false;  // a prediction is good for one decision only
    int best = 0;
    double best_gain = -1e300;
    for (int a = 0; a < kSensingActionCount; ++a) {
      const EntropyPrediction& h = predictions_[a];
      const double gain = params_.robot_weight * (s.robot_entropy - h.robot) +
                          params_.ball_weight * (s.ball_entropy - h.ball) +
                          params_.goal_bearing_weight * (s.goal_bearing_entropy - h.goal_bearing);
      if (gain > best_gain) best_gain = gain, best = a;
    }
    return action_at(best);
  }
  std::unique_ptr<SensingPolicy> clone() const override {
    return std::make_unique<GreedyEntropyPolicy>(params_);
  }

 private:
  GreedyParams params_;
  EntropyPredictions predictions_{};
  bool have_predictions_ = false;
};

class LinearPolicy final : public SensingPolicy {
 public:
  explicit LinearPolicy(LinearPolicyData d) : d_(std::move(d)) {}
  std::string name() const override { return d_.epsilon > 0 ? "epsilon-greedy" : "learned"; }
  SensingAction choose(const AugmentedState& s, Rng& rng) override {
    // The exploration draw happens every decision so that ε does not shift other random streams.
    const double u = rng.uniform();
    const auto random_action = action_at(static_cast<int>(rng.below(kSensingActionCount)));
    if (u < d_.epsilon) return random_action;
    return greedy_action(d_.basis, d_.weights, s);
  }
  std::unique_ptr<SensingPolicy> clone() const override {
    return std::make_unique<LinearPolicy>(*this);
  }

 private:
  LinearPolicyData d_;
};

}  // namespace

std::unique_ptr<SensingPolicy> make_random_policy() { return std::make_unique<RandomPolicy>(); }
std::unique_ptr<SensingPolicy> make_always_policy(SensingAction a) {
  return std::make_unique<AlwaysPolicy>(a);
}
std::unique_ptr<SensingPolicy> make_panning_policy(const ThresholdParams& p) {
  return std::make_unique<PanningPolicy>(p);
}
std::unique_ptr<SensingPolicy> make_pointing_policy(const ThresholdParams& p) {
  return std::make_unique<PointingPolicy>(p);
}
std::unique_ptr<SensingPolicy> make_greedy_entropy_policy(const GreedyParams& params) {
  return std::make_unique<GreedyEntropyPolicy>(params);
}

namespace {
// `inner`, except that while a distance of the state is under `within_cm` it looks at the ball.
class NearRulePolicy final : public SensingPolicy {
 public:
  NearRulePolicy(std::unique_ptr<SensingPolicy> inner, double within_cm,
                 double AugmentedState::*distance_cm, std::string suffix)
      : inner_(std::move(inner)),
        within_cm_(within_cm),
        distance_cm_(distance_cm),
        suffix_(std::move(suffix)) {}
  std::string name() const override { return inner_->name() + suffix_; }
  void begin_episode() override { inner_->begin_episode(); }
  bool wants_entropy_predictions() const override { return inner_->wants_entropy_predictions(); }
  void set_entropy_predictions(const EntropyPredictions& p) override {
    inner_->set_entropy_predictions(p);
  }
  SensingAction choose(const AugmentedState& s, Rng& rng) override {
    // The inner policy chooses every time, so its own random draws stay in step.
    const SensingAction a = inner_->choose(s, rng);
    return s.*distance_cm_ < within_cm_ ? SensingAction::kLookAtBall : a;
  }
  std::unique_ptr<SensingPolicy> clone() const override {
    return std::make_unique<NearRulePolicy>(inner_->clone(), within_cm_, distance_cm_, suffix_);
  }

 private:
  std::unique_ptr<SensingPolicy> inner_;
  double within_cm_;
  double AugmentedState::*distance_cm_;
  std::string suffix_;
};
}  // namespace

std::unique_ptr<SensingPolicy> make_ball_near_policy(std::unique_ptr<SensingPolicy> inner,
                                                     double within_cm) {
  return std::make_unique<NearRulePolicy>(std::move(inner), within_cm,
                                          &AugmentedState::ball_distance_cm, "+ball-near");
}

std::unique_ptr<SensingPolicy> make_opponent_near_policy(std::unique_ptr<SensingPolicy> inner,
                                                         double within_cm) {
  return std::make_unique<NearRulePolicy>(std::move(inner), within_cm,
                                          &AugmentedState::opponent_distance_cm, "+opponent-near");
}

std::unique_ptr<SensingPolicy> make_linear_policy(LinearPolicyData d) {
  return std::make_unique<LinearPolicy>(std::move(d));
}

SensingAction greedy_action(const Basis& basis, const std::vector<double>& w,
                            const AugmentedState& s) {
  return decide(basis, w, s).action;
}

}  // namespace activesense
