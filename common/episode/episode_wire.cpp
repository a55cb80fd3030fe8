// EpisodeResult to and from the wire; see episode_wire.hpp.
#include "episode/episode_wire.hpp"

namespace activesense {

void encode_episode(const EpisodeAddress& a, const EpisodeResult& e, wire::EpisodeMessage& out) {
  wire::encode_episode({a.experiment_id, a.episode_index, a.worker_id, a.policy_version, e.seed,
                        static_cast<std::uint8_t>(e.outcome), e.miss_distance_cm, e.total_return,
                        e.duration_s, a.task},
                       e.states, e.actions, e.rewards, out);
}

EpisodeResult episode_result(const wire::EpisodeView& v) {
  EpisodeResult e;
  e.seed = v.facts.seed;
  e.outcome = static_cast<Outcome>(v.facts.outcome);
  e.miss_distance_cm = v.facts.miss_distance_cm;
  e.total_return = v.facts.total_return;
  e.duration_s = v.facts.duration_s;
  if (v.states.empty()) return e;  // an evaluation episode's facts alone
  e.states.reserve(v.transitions() + 1);
  for (std::size_t t = 0; t <= v.transitions(); ++t) e.states.push_back(v.state(t));
  e.actions.reserve(v.transitions());
  for (std::size_t t = 0; t < v.transitions(); ++t) e.actions.push_back(v.action(t));
  e.rewards.assign(v.rewards.begin(), v.rewards.end());
  return e;
}

}  // namespace activesense
