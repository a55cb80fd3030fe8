// Message conversions and validation; see messages.hpp.
#include "dds/messages.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "dds/dds.hpp"

namespace activesense::dds {

void flatten_state(const AugmentedState& s, double* o) {
  o[0] = s.ball_distance_cm;
  o[1] = s.ball_bearing_rad;
  o[2] = s.goal_bearing_rad;
  o[3] = s.robot_entropy;
  o[4] = s.ball_entropy;
  o[5] = s.goal_bearing_entropy;
  o[6] = s.pan_rad;
  for (int i = 0; i < kSensingActionCount; ++i) o[7 + i] = s.target_pan_rad[i];
  o[16] = s.ball_speed_cm_s;
  o[17] = s.opponent_distance_cm;
  o[18] = s.opponent_free_distance_cm;
  o[19] = s.ball_held ? 1.0 : 0.0;
}

AugmentedState unflatten_state(const double* in) {
  AugmentedState s;
  s.ball_distance_cm = in[0];
  s.ball_bearing_rad = in[1];
  s.goal_bearing_rad = in[2];
  s.robot_entropy = in[3];
  s.ball_entropy = in[4];
  s.goal_bearing_entropy = in[5];
  s.pan_rad = in[6];
  for (int i = 0; i < kSensingActionCount; ++i) s.target_pan_rad[i] = in[7 + i];
  s.ball_speed_cm_s = in[16];
  s.opponent_distance_cm = in[17];
  s.opponent_free_distance_cm = in[18];
  s.ball_held = in[19] != 0.0;
  return s;
}

void encode_episode(const std::string& experiment_id, std::uint64_t index,
                    const std::string& worker_id, std::int64_t policy_version,
                    const EpisodeResult& e, EpisodeMessage& out) {
  out.experiment_id = experiment_id;
  out.worker_id = worker_id;
  out.states.resize(e.states.size() * kStateWidth);
  for (std::size_t t = 0; t < e.states.size(); ++t)
    flatten_state(e.states[t], out.states.data() + t * kStateWidth);
  out.actions.resize(e.actions.size());
  for (std::size_t t = 0; t < e.actions.size(); ++t) out.actions[t] = index_of(e.actions[t]);
  out.rewards = e.rewards;
  auto& m = out.msg;
  m.experiment_id = borrow_string(out.experiment_id);
  m.episode_index = index;
  m.worker_id = borrow_string(out.worker_id);
  m.policy_version = policy_version;
  m.seed = e.seed;
  m.outcome = static_cast<std::uint8_t>(e.outcome);
  m.miss_distance_cm = e.miss_distance_cm;
  m.total_return = e.total_return;
  m.duration_s = e.duration_s;
  m.state_width = kStateWidth;
  m.states = borrow_sequence<dds_sequence_double>(out.states);
  m.actions = borrow_sequence<dds_sequence_octet>(out.actions);
  m.rewards = borrow_sequence<dds_sequence_double>(out.rewards);
}

std::string order_partition(const std::string& worker_id) {
  std::string p = "activesense.orders." + worker_id;
  for (char& c : p)
    if (c == '*' || c == '?' || c == '[' || c == ']' || c == '\\') c = '_';
  return p;
}

namespace {
// Branch-free on the exponent bits, so the compiler vectorises it: every episode is checked on
// the ingest path.
bool all_finite(const double* v, std::size_t n) {
  constexpr std::uint64_t kExponent = 0x7ff0000000000000ULL;
  std::uint64_t bad = 0;
  for (std::size_t i = 0; i < n; ++i) {
    std::uint64_t bits;
    std::memcpy(&bits, v + i, sizeof bits);
    bad |= static_cast<std::uint64_t>((bits & kExponent) == kExponent);
  }
  return bad == 0;
}
}  // namespace

Status check_episode(const activesense_msg_EpisodeResult& m) {
  using R = Status;
  if (m.state_width != kStateWidth)
    return R::failure("state width " + std::to_string(m.state_width) + ", expected " +
                      std::to_string(kStateWidth));
  const std::size_t t = m.actions._length;
  if (t == 0) return R::failure("an episode needs at least one transition");
  if (m.rewards._length != t) return R::failure("rewards and actions differ in length");
  if (m.states._length != (t + 1) * kStateWidth)
    return R::failure("states must hold (transitions + 1) x state width values");
  if (m.outcome >= kOutcomeCount) return R::failure("unknown outcome");
  if (!std::isfinite(m.total_return) || !std::isfinite(m.duration_s) || m.duration_s < 0)
    return R::failure("return and duration must be finite");
  if (!all_finite(m.states._buffer, m.states._length)) return R::failure("states must be finite");
  for (std::size_t i = 0; i <= t; ++i) {
    const double* s = m.states._buffer + i * kStateWidth;
    if (s[0] < 0.0) return R::failure("ball distance must be >= 0");
    if (s[19] != 0.0 && s[19] != 1.0) return R::failure("ball_held must be 0 or 1");
  }
  std::uint8_t largest_action = 0;
  for (std::size_t i = 0; i < t; ++i)
    largest_action = std::max(largest_action, m.actions._buffer[i]);
  if (largest_action >= kSensingActionCount) return R::failure("unknown action index");
  if (!all_finite(m.rewards._buffer, t)) return R::failure("rewards must be finite");
  return ok_status();
}

void encode_policy(const std::string& experiment_id, std::int64_t version,
                   const LinearPolicyData* policy, PolicyMessage& out) {
  out.experiment_id = experiment_id;
  out.basis_id = policy ? policy->basis.id() : "random";
  out.weights = policy ? policy->weights : std::vector<double>{};
  auto& m = out.msg;
  m.experiment_id = borrow_string(out.experiment_id);
  m.version = version;
  m.epsilon = policy ? policy->epsilon : 1.0;
  m.basis_id = borrow_string(out.basis_id);
  m.opponent = policy && policy->basis.opponent;
  m.held_block = policy && policy->basis.held_block;
  m.entropy_squares = policy && policy->basis.entropy_squares;
  m.weights = borrow_sequence<dds_sequence_double>(out.weights);
}

Result<std::unique_ptr<SensingPolicy>> decode_policy(const activesense_msg_Policy& m) {
  using R = Result<std::unique_ptr<SensingPolicy>>;
  if (m.version == 0) return R(make_random_policy());
  LinearPolicyData d;
  d.basis.opponent = m.opponent;
  d.basis.held_block = m.held_block;
  d.basis.entropy_squares = m.entropy_squares;
  if (m.basis_id == nullptr || d.basis.id() != m.basis_id)
    return R::failure("policy basis id does not match its flags");
  if (m.weights._length != static_cast<std::uint32_t>(d.basis.size()))
    return R::failure("policy has " + std::to_string(m.weights._length) + " weights, basis " +
                      d.basis.id() + " needs " + std::to_string(d.basis.size()));
  if (!(m.epsilon >= 0.0 && m.epsilon <= 1.0)) return R::failure("epsilon must be in [0, 1]");
  d.epsilon = m.epsilon;
  d.weights.assign(m.weights._buffer, m.weights._buffer + m.weights._length);
  for (double w : d.weights)
    if (!std::isfinite(w)) return R::failure("policy weights must be finite");
  return R(make_linear_policy(std::move(d)));
}

}  // namespace activesense::dds
