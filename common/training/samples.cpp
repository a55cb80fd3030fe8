// Sample storage and the logged-sample format; see samples.hpp.
#include "training/samples.hpp"

#include <cmath>
#include <istream>
#include <ostream>

#include "config/experiment_config.hpp"
#include "policy/state_json.hpp"
#include "training/sample_lines.hpp"

namespace activesense {

SampleSet::SampleSet(Basis basis) : basis_(basis) {
  problem_.feature_count = basis_.size();
  problem_.action_count = kSensingActionCount;
  problem_.max_next_nonzeros = 2 * basis_.block_size();  // two intervals at most
  problem_.next_features = [this](std::int64_t next, int action, int* idx, double* val) {
    return basis_.features(next_states_[static_cast<std::size_t>(next)], action_at(action), idx,
                           val);
  };
}

void SampleSet::add(const AugmentedState& s, SensingAction a, double reward, bool absorbing,
                    const AugmentedState& next) {
  int idx[kMaxActiveFeatures];
  double val[kMaxActiveFeatures];
  const int n = basis_.features(s, a, idx, val);
  problem_.add(idx, val, n, reward, absorbing, static_cast<std::int64_t>(next_states_.size()));
  next_states_.push_back(next);
}

void SampleSet::truncate(std::size_t transitions, std::size_t episodes) {
  if (transitions >= size()) return;
  lspi::Problem& p = problem_;
  p.phi_index.resize(static_cast<std::size_t>(p.phi_offset[transitions]));
  p.phi_value.resize(p.phi_index.size());
  p.phi_offset.resize(transitions + 1);
  p.reward.resize(transitions);
  p.absorbing.resize(transitions);
  p.next_state.resize(transitions);
  next_states_.resize(transitions);
  episodes_ = episodes;
}

void SampleSet::add_episode(const EpisodeResult& e) {
  const int n = e.transition_count();
  for (int t = 0; t < n; ++t)
    add(e.states[t], e.actions[t], e.rewards[t], t + 1 == n, e.states[t + 1]);
  ++episodes_;
}

void write_sample_lines(std::ostream& out, const EpisodeResult& e) {
  const int n = e.transition_count();
  for (int t = 0; t < n; ++t) {
    nlohmann::json j = {{"s", state_to_json(e.states[t])},
                        {"a", std::string(name_of(e.actions[t]))},
                        {"r", e.rewards[t]},
                        {"absorbing", t + 1 == n},
                        {"s_next", state_to_json(e.states[t + 1])}};
    out << j.dump() << '\n';
  }
}

Status read_sample_lines(std::istream& in, SampleSet& samples) {
  return sample_lines::read(in, [&](const nlohmann::json& j) -> Status {
    if (!j.contains("s") || !j.contains("a") || !j.contains("r"))
      return error_status("needs \"s\", \"a\" and \"r\"");
    auto s = state_from_json(j["s"]);
    if (!s) return s.error_value();
    if (!j["a"].is_string()) return error_status("\"a\" must be an action name");
    const auto a = action_named(j["a"].get<std::string>());
    if (!a) return error_status("unknown action \"" + j["a"].get<std::string>() + "\"");
    auto outcome = sample_lines::outcome_of(j);
    if (!outcome) return outcome.error_value();
    AugmentedState next = s.value();
    if (j.contains("s_next")) {
      auto sn = state_from_json(j["s_next"]);
      if (!sn) return sn.error_value("s_next: ");
      next = sn.value();
    } else if (!outcome->absorbing) {
      return error_status("a sample that is not absorbing needs \"s_next\"");
    }
    if (static_cast<double>(samples.size() + 1) * sample_bytes_per_transition() >
        static_cast<double>(kMemoryBudgetBytes))
      return error_status("more than " + std::to_string(samples.size()) + " samples (" +
                          std::to_string(sample_bytes_per_transition()) +
                          " bytes each) exceed the " + std::to_string(kMemoryBudgetBytes >> 30) +
                          " GiB a run may hold");
    samples.add(s.value(), *a, outcome->reward, outcome->absorbing, next);
    return ok_status();
  });
}

}  // namespace activesense
