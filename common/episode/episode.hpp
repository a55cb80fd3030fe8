// One episode of the goal-scoring task, end to end: the world, the estimator, the fixed controllers
// and a sensing policy that decides every 0.5 s. Records every ⟨s, a, r, s′⟩ as augmented states
// (not features, so that a basis can change later without new episodes) and ends with the paper's
// rewards and outcome. Deterministic: the same configuration and seed give the same episode bit for
// bit. run_episode is thread-safe for distinct policies (each thread clones its own).
#pragma once

#include <cstdint>
#include <iosfwd>
#include <string_view>
#include <vector>

#include "control/controllers.hpp"
#include "episode/episode_params.hpp"
#include "estimation/filter.hpp"
#include "policy/sensing_policy.hpp"
#include "sim/params.hpp"
#include "status/result.hpp"

namespace activesense {

enum class Outcome : std::uint8_t { kGoal, kMiss, kKickFailure, kLostBall, kTimeLimit };
inline constexpr int kOutcomeCount = 5;
std::string_view outcome_name(Outcome o);

// The reward of a miss, linear in the miss distance from the post (the paper's case 2).
double miss_reward(const RewardParams& r, double miss_distance_cm);

// The lost-ball rule's blind look: a decision that looked at the ball, saw no ball and did not hold
// it. A look whose view was blocked by the opponent (ball_hidden_by_opponent in a frame of it: the
// robot saw the opponent where it looked for the ball) is not blind; like any other non-blind
// decision it breaks the run. The 4 s rule is unchanged: a ball hidden that long is lost.
bool is_blind_ball_look(SensingAction action, bool ball_seen, bool ball_hidden_by_opponent,
                        bool holding);

struct EpisodeResult {
  std::uint64_t seed = 0;
  Outcome outcome = Outcome::kTimeLimit;
  double miss_distance_cm = 0.0;  // with kMiss; infinite when the ball never reached the line
  double total_return = 0.0;      // undiscounted sum of rewards
  double duration_s = 0.0;
  // states[t] is s_t; the sample t is (states[t], actions[t], rewards[t], states[t + 1]); the last
  // sample is absorbing.
  std::vector<AugmentedState> states;
  std::vector<SensingAction> actions;
  std::vector<double> rewards;
  // The decision during which the opponent kicked (its one kick); -1: no kick. Decisions up to
  // and including it were made before the kick.
  int opponent_kick_decision = -1;
  int transition_count() const { return static_cast<int>(actions.size()); }
};

// Optional frame-by-frame record (JSON lines) for debugging and plots.
struct TraceOptions {
  std::ostream* out = nullptr;
};

// Fails (invalid argument, naming the fields) only when no start placement is found: a
// configuration that passed validate_config never does in practice (see sim/start_placement.hpp).
Result<EpisodeResult> run_episode(const EpisodeConfig& config, SensingPolicy& policy,
                                  std::uint64_t seed, const TraceOptions& trace = {});

// Random-number streams of one episode, derived from its seed.
enum class EpisodeStream : std::uint64_t {
  kStart = 0,
  kWorld = 1,
  kFilter = 2,
  kPolicy = 3,
  kPrediction = 4
};

}  // namespace activesense
