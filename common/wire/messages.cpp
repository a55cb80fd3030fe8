// Message encoding, decoding and validation; see messages.hpp.
#include "wire/messages.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <utility>
#include <nlohmann/json.hpp>

#include "dds/dds.hpp"
#include "policy/policy_file.hpp"
#include "wire/topics.hpp"

namespace activesense::wire {
namespace {

using dds::borrow_sequence;
using dds::borrow_string;

// A present string of at most `max` bytes (the C types give null for a missing one).
Result<std::string_view> text_field(const char* s, std::string_view field, std::size_t max) {
  if (s == nullptr) return Error{ErrorKind::kInvalidArgument, std::string(field) + " is missing"};
  const std::size_t n = ::strnlen(s, max + 1);
  if (n > max)
    return Error{ErrorKind::kInvalidArgument,
                 std::string(field) + " is longer than " + std::to_string(max) + " bytes"};
  return std::string_view(s, n);
}

Result<ExperimentId> id_field(const char* s, std::string_view field) {
  auto t = text_field(s, field, ExperimentId::kMaxLength);
  if (!t) return t.error_value();
  return ExperimentId::parse(t.value(), field);
}

Result<std::string_view> process_id_field(const char* s, std::string_view field) {
  auto t = text_field(s, field, kMaxProcessIdLength);
  if (!t) return t;
  if (Status c = check_process_id(t.value(), field); !c) return c.error_value();
  return t;
}

// Branch-free on the exponent bits, so the compiler vectorises it: every episode is checked on
// the ingest path. The index of the first bad value is looked for only once one is known.
bool all_finite(const double* v, std::size_t n) {
  // A value is infinite or NaN when its exponent bits are all ones, i.e. when adding one unit of
  // the exponent to them carries into the sign bit. Adds, ands and ors only: the compiler makes
  // SSE2 vectors of it (a 64-bit compare per value needs SSE4.1 and stayed scalar, 0.3 us of the
  // learner's receive thread per episode).
  constexpr std::uint64_t kExponent = 0x7ff0000000000000ULL;
  constexpr std::uint64_t kExponentUnit = 0x0010000000000000ULL;
  std::uint64_t carries = 0;
  for (std::size_t i = 0; i < n; ++i) {
    std::uint64_t bits;
    std::memcpy(&bits, v + i, sizeof bits);
    carries |= (bits & kExponent) + kExponentUnit;
  }
  return (carries >> 63) == 0;
}
std::size_t first_non_finite(const double* v, std::size_t n) {
  std::size_t i = 0;
  while (i < n && std::isfinite(v[i])) ++i;
  return i;
}

constexpr const char* kStateFieldNames[kStateWidth] = {"ball_distance_cm",
                                                       "ball_bearing_rad",
                                                       "goal_bearing_rad",
                                                       "robot_entropy",
                                                       "ball_entropy",
                                                       "goal_bearing_entropy",
                                                       "pan_rad",
                                                       "target_pan_rad[0]",
                                                       "target_pan_rad[1]",
                                                       "target_pan_rad[2]",
                                                       "target_pan_rad[3]",
                                                       "target_pan_rad[4]",
                                                       "target_pan_rad[5]",
                                                       "target_pan_rad[6]",
                                                       "target_pan_rad[7]",
                                                       "target_pan_rad[8]",
                                                       "ball_speed_cm_s",
                                                       "opponent_distance_cm",
                                                       "opponent_free_distance_cm",
                                                       "ball_held"};

// The action names a policy carries, as the NUL-terminated texts the message points to.
constexpr const char* kActionNameTexts[kSensingActionCount] = {
    "ball",    "marker0", "marker1",     "marker2", "marker3",
    "marker4", "marker5", "target_goal", "own_goal"};

std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", v);
  return b;
}

Error invalid(std::string m) { return Error{ErrorKind::kInvalidArgument, std::move(m)}; }

Status attempt_ok(std::int32_t attempt, const char* what) {
  if (attempt < 1)
    return error_status(std::string(what) + "attempt must be >= 1, got " + std::to_string(attempt));
  return ok_status();
}

// The state an Experiment asks for: RUNNING or STOPPED, nothing else.
Result<ExperimentState> wanted_state(const char* s) {
  auto text = text_field(s, "state", 32);
  if (!text) return text.error_value();
  const auto state = parse_state(text.value());
  if (state != ExperimentState::kRunning && state != ExperimentState::kStopped)
    return invalid("state '" + std::string(text.value()) + "' is not RUNNING or STOPPED");
  return *state;
}

// A policy file of `experiment` learned after `batch` (what a robot will download): version
// batch + 1, or batch + 2 when the experiment was warm-started (version 1 is then the warm start,
// which acts from the first batch on); its version.
Result<std::int64_t> check_policy_json(std::string_view text, const ExperimentId& experiment,
                                       std::int32_t batch) {
  using R = Result<std::int64_t>;
  auto j = nlohmann::json::parse(text, nullptr, false);
  if (j.is_discarded()) return R::failure("policy_json is not JSON");
  auto file = policy_from_json(j);
  if (!file) return R::failure("policy_json: " + file.error());
  if (file->experiment != experiment.str())
    return R::failure("policy_json is experiment '" + file->experiment + "''s, not '" +
                      experiment.str() + "''s");
  const std::int64_t first = std::int64_t{batch} + 1;
  if (file->policy_version != first && file->policy_version != first + 1)
    return R::failure("policy_json has policy version " + std::to_string(file->policy_version) +
                      ", batch " + std::to_string(batch) + " learns version " +
                      std::to_string(first) + " (or " + std::to_string(first + 1) +
                      " when warm-started)");
  return file->policy_version;
}

}  // namespace

Status check_assigned_learner(std::string_view text, std::string_view field) {
  if (text.empty() || text == kAnyLearner) return ok_status();
  return check_process_id(text, field);
}

namespace {
constexpr std::string_view kWorkerPrefix = "activesense.worker.";
}

std::string worker_partition(const std::string& worker_id) {
  std::string p = std::string(kWorkerPrefix) + worker_id;
  for (char& c : p)
    if (c == '*' || c == '?' || c == '[' || c == ']' || c == '\\') c = '_';
  return p;
}

std::string worker_of_partition(const std::string& partition) {
  if (partition.size() <= kWorkerPrefix.size() ||
      partition.compare(0, kWorkerPrefix.size(), kWorkerPrefix) != 0)
    return {};
  std::string id = partition.substr(kWorkerPrefix.size());
  // Only a partition worker_partition makes names a worker: a checked id, unchanged.
  if (!check_process_id(id, "worker") || worker_partition(id) != partition) return {};
  return id;
}

// ---- Experiment

activesense_msg_Experiment to_message(const Experiment& e) {
  activesense_msg_Experiment m{};
  m.experiment_id = borrow_string(e.id.str());
  m.config_json = borrow_string(e.config_json);
  m.warm_start_json = borrow_string(e.warm_start_json);
  m.learner_id = borrow_string(e.learner_id);
  m.attempt = e.attempt;
  m.state = borrow_string(state_name(e.state).data());  // names are NUL-terminated literals
  return m;
}

Result<Experiment> decode_experiment(const activesense_msg_Experiment& m) {
  auto id = id_field(m.experiment_id, "experiment_id");
  if (!id) return id.error_value("Experiment: ");
  auto config = text_field(m.config_json, "config_json", kMaxConfigBytes);
  if (!config) return config.error_value("Experiment: ");
  if (config->empty()) return invalid("Experiment: config_json is empty");
  auto warm = text_field(m.warm_start_json, "warm_start_json", kMaxWarmStartBytes);
  if (!warm) return warm.error_value("Experiment: ");
  auto learner = text_field(m.learner_id, "learner_id", kMaxProcessIdLength);
  if (!learner) return learner.error_value("Experiment: ");
  if (Status s = check_assigned_learner(learner.value()); !s) return s.error_value("Experiment: ");
  if (Status s = attempt_ok(m.attempt, "Experiment: "); !s) return s.error_value();
  auto state = wanted_state(m.state);
  if (!state) return state.error_value("Experiment: ");
  return Experiment{std::move(id.value()),
                    std::string(config.value()),
                    std::string(warm.value()),
                    std::string(learner.value()),
                    m.attempt,
                    state.value()};
}

// ---- WorkOrder

activesense_msg_WorkOrder to_message(const WorkOrder& o) {
  activesense_msg_WorkOrder m{};
  m.experiment_id = borrow_string(o.experiment.str());
  m.worker_id = borrow_string(o.worker_id);
  m.order_id = o.order_id;
  m.policy_version = o.policy_version;
  m.config_json = borrow_string(o.config_json);
  m.episode_indices = borrow_sequence<dds_sequence_unsigned_long_long>(o.episode_indices);
  m.task_json = borrow_string(o.task_json);
  return m;
}

Result<WorkOrder> decode_work_order(const activesense_msg_WorkOrder& m) {
  constexpr const char* kWhat = "WorkOrder: ";
  auto id = id_field(m.experiment_id, "experiment_id");
  if (!id) return id.error_value(kWhat);
  auto worker = process_id_field(m.worker_id, "worker_id");
  if (!worker) return worker.error_value(kWhat);
  if (m.order_id == 0) return invalid("WorkOrder: order_id must be > 0");
  if (m.policy_version < 0)
    return invalid("WorkOrder: policy_version must be >= 0, got " +
                   std::to_string(m.policy_version));
  auto config = text_field(m.config_json, "config_json", kMaxConfigBytes);
  if (!config) return config.error_value(kWhat);
  if (config->empty()) return invalid("WorkOrder: config_json is empty");
  const auto& seq = m.episode_indices;
  if (seq._length == 0) return invalid("WorkOrder: episode_indices is empty");
  if (seq._length > kMaxOrderEpisodes)
    return invalid("WorkOrder: episode_indices holds " + std::to_string(seq._length) +
                   " episodes, at most " + std::to_string(kMaxOrderEpisodes) + " allowed");
  if (seq._buffer == nullptr) return invalid("WorkOrder: episode_indices has no data");
  for (std::uint32_t i = 0; i < seq._length; ++i)
    if (seq._buffer[i] > kMaxEpisodeIndex)
      return invalid("WorkOrder: episode_indices[" + std::to_string(i) +
                     "] = " + std::to_string(seq._buffer[i]) + " is beyond 2^40 - 1");
  auto task = text_field(m.task_json, "task_json", kMaxTaskBytes);
  if (!task) return task.error_value(kWhat);
  WorkOrder o{std::move(id.value()),    std::string(worker.value()), m.order_id,
              m.policy_version,         std::string(config.value()), {},
              std::string(task.value())};
  o.episode_indices.assign(seq._buffer, seq._buffer + seq._length);
  return o;
}

// ---- Policy

Status check_basis(const Basis& b) {
  const auto edges_ok = [](const auto& edges, const char* name) -> Status {
    for (std::size_t i = 0; i < edges.size(); ++i) {
      if (!std::isfinite(edges[i]) || edges[i] < 0.0)
        return error_status(std::string(name) + "[" + std::to_string(i) +
                            "] must be finite and >= 0, got " + num(edges[i]));
      if (i > 0 && !(edges[i] > edges[i - 1]))
        return error_status(std::string(name) + " must increase, got " + num(edges[i - 1]) +
                            " then " + num(edges[i]));
    }
    return ok_status();
  };
  if (Status s = edges_ok(b.tiling_one_edges_cm, "tiling_one_edges_cm"); !s) return s;
  if (Status s = edges_ok(b.tiling_two_edges_cm, "tiling_two_edges_cm"); !s) return s;
  const std::pair<const char*, double> positive[] = {
      {"tiling_weight", b.tiling_weight},
      {"ball_bearing_scale", b.ball_bearing_scale},
      {"robot_entropy_scale", b.robot_entropy_scale},
      {"ball_entropy_scale", b.ball_entropy_scale},
      {"goal_bearing_entropy_scale", b.goal_bearing_entropy_scale},
      {"pan_distance_scale", b.pan_distance_scale},
      {"ball_speed_scale", b.ball_speed_scale},
      {"opponent_distance_scale", b.opponent_distance_scale}};
  for (const auto& [name, v] : positive)
    if (!std::isfinite(v) || !(v > 0.0) || v > 1e6)
      return error_status(std::string(name) + " must be finite, > 0 and <= 1e6, got " + num(v));
  return ok_status();
}

activesense_msg_Policy to_message(const Policy& p, PolicyScratch& scratch) {
  activesense_msg_Policy m{};
  m.experiment_id = borrow_string(p.experiment.str());
  m.version = p.version;
  m.actions._length = m.actions._maximum = kSensingActionCount;
  m.actions._buffer = const_cast<char**>(kActionNameTexts);
  m.actions._release = false;
  auto& mb = m.basis;
  if (!p.linear) {
    scratch.basis_id = "random";
    m.epsilon = 1.0;
    mb.id = borrow_string(scratch.basis_id);
    return m;
  }
  const LinearPolicyData& d = *p.linear;
  const Basis& b = d.basis;
  scratch.basis_id = b.id();
  m.epsilon = d.epsilon;
  mb.id = borrow_string(scratch.basis_id);
  mb.opponent = b.opponent;
  mb.held_block = b.held_block;
  mb.entropy_squares = b.entropy_squares;
  mb.distance_intervals = kDistanceIntervals;
  mb.tiling_one_edges_cm = borrow_sequence<dds_sequence_double>(b.tiling_one_edges_cm);
  mb.tiling_two_edges_cm = borrow_sequence<dds_sequence_double>(b.tiling_two_edges_cm);
  mb.tiling_weight = b.tiling_weight;
  mb.ball_bearing_scale = b.ball_bearing_scale;
  mb.robot_entropy_scale = b.robot_entropy_scale;
  mb.ball_entropy_scale = b.ball_entropy_scale;
  mb.goal_bearing_entropy_scale = b.goal_bearing_entropy_scale;
  mb.pan_distance_scale = b.pan_distance_scale;
  mb.ball_speed_scale = b.ball_speed_scale;
  mb.opponent_distance_scale = b.opponent_distance_scale;
  mb.size = static_cast<std::uint32_t>(b.size());
  m.weights = borrow_sequence<dds_sequence_double>(d.weights);
  return m;
}

Result<Policy> decode_policy(const activesense_msg_Policy& m) {
  const auto bad = [](const std::string& why) { return invalid("Policy: " + why); };
  auto id = id_field(m.experiment_id, "experiment_id");
  if (!id) return id.error_value("Policy: ");
  if (m.version < 0) return bad("version must be >= 0, got " + std::to_string(m.version));
  if (m.actions._length != kSensingActionCount)
    return bad("actions must name the " + std::to_string(kSensingActionCount) +
               " sensing actions, got " + std::to_string(m.actions._length));
  for (int i = 0; i < kSensingActionCount; ++i) {
    const char* a = m.actions._buffer ? m.actions._buffer[i] : nullptr;
    if (a == nullptr || kSensingActionNames[i] != std::string_view(a))
      return bad("action " + std::to_string(i) + " must be " + std::string(kSensingActionNames[i]));
  }
  if (m.version == 0) {
    if (m.weights._length != 0) return bad("version 0 is the random policy and has no weights");
    return Policy{std::move(id.value()), 0, std::nullopt};
  }
  if (!(m.epsilon >= 0.0 && m.epsilon <= 1.0))
    return bad("epsilon must be in [0, 1], got " + num(m.epsilon));
  const auto& mb = m.basis;
  LinearPolicyData d;
  d.epsilon = m.epsilon;
  Basis& b = d.basis;
  b.opponent = mb.opponent;
  b.held_block = mb.held_block;
  b.entropy_squares = mb.entropy_squares;
  auto basis_id = text_field(mb.id, "basis.id", 256);
  if (!basis_id) return basis_id.error_value("Policy: ");
  if (basis_id.value() != b.id())
    return bad("basis.id '" + std::string(basis_id.value()) + "' does not match its flags (" +
               b.id() + ")");
  if (mb.distance_intervals != static_cast<std::uint32_t>(kDistanceIntervals))
    return bad("basis.distance_intervals must be " + std::to_string(kDistanceIntervals) + ", got " +
               std::to_string(mb.distance_intervals));
  const auto edges = [&](const dds_sequence_double& s, auto& into, const char* name) -> Status {
    if (s._length != into.size() || s._buffer == nullptr)
      return error_status("Policy: basis." + std::string(name) + " must hold " +
                          std::to_string(into.size()) + " edges, got " + std::to_string(s._length));
    std::copy(s._buffer, s._buffer + s._length, into.begin());
    return ok_status();
  };
  if (Status s = edges(mb.tiling_one_edges_cm, b.tiling_one_edges_cm, "tiling_one_edges_cm"); !s)
    return s.error_value();
  if (Status s = edges(mb.tiling_two_edges_cm, b.tiling_two_edges_cm, "tiling_two_edges_cm"); !s)
    return s.error_value();
  b.tiling_weight = mb.tiling_weight;
  b.ball_bearing_scale = mb.ball_bearing_scale;
  b.robot_entropy_scale = mb.robot_entropy_scale;
  b.ball_entropy_scale = mb.ball_entropy_scale;
  b.goal_bearing_entropy_scale = mb.goal_bearing_entropy_scale;
  b.pan_distance_scale = mb.pan_distance_scale;
  b.ball_speed_scale = mb.ball_speed_scale;
  b.opponent_distance_scale = mb.opponent_distance_scale;
  if (Status s = check_basis(b); !s) return s.error_value("Policy: basis.");
  if (mb.size != static_cast<std::uint32_t>(b.size()))
    return bad("basis.size " + std::to_string(mb.size) + " does not match basis " + b.id() + " (" +
               std::to_string(b.size()) + " features)");
  if (m.weights._length != static_cast<std::uint32_t>(b.size()) || m.weights._buffer == nullptr)
    return bad("weights hold " + std::to_string(m.weights._length) + " values, basis " + b.id() +
               " needs " + std::to_string(b.size()));
  if (!all_finite(m.weights._buffer, m.weights._length))
    return bad("weights[" + std::to_string(first_non_finite(m.weights._buffer, m.weights._length)) +
               "] is not finite");
  d.weights.assign(m.weights._buffer, m.weights._buffer + m.weights._length);
  return Policy{std::move(id.value()), m.version, std::move(d)};
}

std::unique_ptr<SensingPolicy> make_sensing_policy(const Policy& p) {
  return p.linear ? make_linear_policy(*p.linear) : make_random_policy();
}

// ---- EpisodeResult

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

void encode_episode(const EpisodeFacts& f, std::span<const AugmentedState> states,
                    std::span<const SensingAction> actions, std::span<const double> rewards,
                    EpisodeMessage& out) {
  out.experiment_id.assign(f.experiment_id);
  out.worker_id.assign(f.worker_id);
  out.states.resize(states.size() * kStateWidth);
  for (std::size_t t = 0; t < states.size(); ++t)
    flatten_state(states[t], out.states.data() + t * kStateWidth);
  out.actions.resize(actions.size());
  for (std::size_t t = 0; t < actions.size(); ++t)
    out.actions[t] = static_cast<std::uint8_t>(index_of(actions[t]));
  out.rewards.assign(rewards.begin(), rewards.end());
  auto& m = out.msg;
  m.experiment_id = borrow_string(out.experiment_id);
  m.episode_index = f.episode_index;
  m.worker_id = borrow_string(out.worker_id);
  m.policy_version = f.policy_version;
  m.seed = f.seed;
  m.outcome = f.outcome;
  m.miss_distance_cm = f.miss_distance_cm;
  m.total_return = f.total_return;
  m.duration_s = f.duration_s;
  m.task = f.task;
  m.state_width = kStateWidth;
  m.states = borrow_sequence<dds_sequence_double>(out.states);
  m.actions = borrow_sequence<dds_sequence_octet>(out.actions);
  m.rewards = borrow_sequence<dds_sequence_double>(out.rewards);
}

void encode_episode(const Episode& e, EpisodeMessage& out) {
  encode_episode({e.experiment.str(), e.episode_index, e.worker_id, e.policy_version, e.seed,
                  e.outcome, e.miss_distance_cm, e.total_return, e.duration_s, e.task},
                 e.states, e.actions, e.rewards, out);
}

Result<EpisodeView> decode_episode(const activesense_msg_EpisodeResult& m) {
  using R = Result<EpisodeView>;
  const auto bad = [](const std::string& why) { return R(invalid("EpisodeResult: " + why)); };
  EpisodeView v;
  auto id = text_field(m.experiment_id, "experiment_id", ExperimentId::kMaxLength);
  if (!id) return id.error_value("EpisodeResult: ");
  if (Status s = ExperimentId::check(id.value(), "experiment_id"); !s)
    return s.error_value("EpisodeResult: ");
  auto worker = process_id_field(m.worker_id, "worker_id");
  if (!worker) return worker.error_value("EpisodeResult: ");
  if (m.episode_index > kMaxEpisodeIndex)
    return bad("episode_index " + std::to_string(m.episode_index) + " is beyond 2^40 - 1");
  if (m.policy_version < 0)
    return bad("policy_version must be >= 0, got " + std::to_string(m.policy_version));
  if (m.outcome >= kOutcomeCodes)
    return bad("outcome " + std::to_string(m.outcome) + " is not an outcome code (0 to " +
               std::to_string(kOutcomeCodes - 1) + ")");
  // +inf: the ball never reached the goal line (a miss only); see the header.
  const bool miss = m.outcome == kOutcomeMiss;
  if (std::isnan(m.miss_distance_cm) || m.miss_distance_cm < 0.0 ||
      (!miss && m.miss_distance_cm != 0.0))
    return bad("miss_distance_cm " + num(m.miss_distance_cm) +
               (miss ? " must be >= 0 (or +inf)" : " must be 0 unless the outcome is a miss"));
  if (!std::isfinite(m.total_return)) return bad("total_return must be finite");
  if (!std::isfinite(m.duration_s) || m.duration_s < 0.0)
    return bad("duration_s must be finite and >= 0, got " + num(m.duration_s));
  if (m.state_width != kStateWidth)
    return bad("state_width " + std::to_string(m.state_width) + ", expected " +
               std::to_string(kStateWidth));
  const std::size_t t = m.actions._length;
  if (t == 0) {
    // An evaluation episode as its facts alone (see the header).
    if (m.task == 0)
      return bad("a training episode (task 0) needs at least one transition (actions is empty)");
    if (m.rewards._length != 0 || m.states._length != 0)
      return bad("an episode without transitions carries no states and no rewards, got " +
                 std::to_string(m.states._length) + " state values and " +
                 std::to_string(m.rewards._length) + " rewards");
    v.facts = {id.value(), m.episode_index,    worker.value(), m.policy_version, m.seed,
               m.outcome,  m.miss_distance_cm, m.total_return, m.duration_s,     m.task};
    return v;
  }
  if (t > kMaxTransitions)
    return bad("actions holds " + std::to_string(t) + " transitions, at most " +
               std::to_string(kMaxTransitions) + " allowed");
  if (m.rewards._length != t)
    return bad("rewards holds " + std::to_string(m.rewards._length) + " values, actions " +
               std::to_string(t));
  if (m.states._length != (t + 1) * kStateWidth)
    return bad(
        "states holds " + std::to_string(m.states._length) +
        " values, (transitions + 1) x state_width = " + std::to_string((t + 1) * kStateWidth));
  if (m.states._buffer == nullptr || m.actions._buffer == nullptr || m.rewards._buffer == nullptr)
    return bad("a sequence has a length but no data");
  const double* s = m.states._buffer;
  if (!all_finite(s, m.states._length)) {
    const std::size_t i = first_non_finite(s, m.states._length);
    return bad("states: " + std::string(kStateFieldNames[i % kStateWidth]) + " of state " +
               std::to_string(i / kStateWidth) + " is not finite");
  }
  for (std::size_t i = 0; i <= t; ++i) {
    const double* row = s + i * kStateWidth;
    if (row[0] < 0.0)
      return bad("states: ball_distance_cm of state " + std::to_string(i) + " is negative");
    if (row[19] != 0.0 && row[19] != 1.0)
      return bad("states: ball_held of state " + std::to_string(i) + " must be 0 or 1, got " +
                 num(row[19]));
  }
  std::uint8_t largest_action = 0;
  for (std::size_t i = 0; i < t; ++i)
    largest_action = std::max(largest_action, m.actions._buffer[i]);
  if (largest_action >= kSensingActionCount) {
    std::size_t i = 0;
    while (m.actions._buffer[i] < kSensingActionCount) ++i;
    return bad("actions[" + std::to_string(i) + "] = " + std::to_string(m.actions._buffer[i]) +
               " is not a sensing action (0 to " + std::to_string(kSensingActionCount - 1) + ")");
  }
  if (!all_finite(m.rewards._buffer, t))
    return bad("rewards[" + std::to_string(first_non_finite(m.rewards._buffer, t)) +
               "] is not finite");
  v.facts = {id.value(), m.episode_index,    worker.value(), m.policy_version, m.seed,
             m.outcome,  m.miss_distance_cm, m.total_return, m.duration_s,     m.task};
  v.states = {s, m.states._length};
  v.actions = {m.actions._buffer, t};
  v.rewards = {m.rewards._buffer, t};
  return v;
}

namespace {

// A forward reader of XCDR1 in native byte order: alignment relative to the data's start, at most
// 8; every read bounds-checked, values copied out with memcpy (no misaligned loads).
class CdrReader {
 public:
  explicit CdrReader(std::span<const unsigned char> d) : d_(d) {}
  bool ok() const { return ok_; }
  bool at_end() const {
    // XCDR1 pads the serialised data to a multiple of 4 bytes.
    return ok_ && d_.size() - at_ < 4 &&
           std::all_of(d_.begin() + at_, d_.end(), [](auto b) { return b == 0; });
  }
  template <typename T>
  T scalar() {
    T v{};
    if (align(sizeof(T)) && room(sizeof(T))) {
      std::memcpy(&v, d_.data() + at_, sizeof(T));
      at_ += sizeof(T);
    }
    return v;
  }
  // A string's bytes up to and including its NUL, or nullptr.
  char* string() {
    const auto n = scalar<std::uint32_t>();
    if (!ok_ || n == 0 || !room(n) || d_[at_ + n - 1] != 0) return fail<char>();
    // The C type's strings are not const; decode_episode only reads them.
    char* s = const_cast<char*>(reinterpret_cast<const char*>(d_.data() + at_));
    at_ += n;
    return s;
  }
  // A sequence's elements (count of them), or nullptr when there are none or on failure.
  template <typename T>
  T* sequence(std::uint32_t& count) {
    count = scalar<std::uint32_t>();
    if (!ok_ || count == 0) return nullptr;
    if (!align(sizeof(T)) || !room(std::size_t{count} * sizeof(T))) return fail<T>();
    const unsigned char* p = d_.data() + at_;
    if (reinterpret_cast<std::uintptr_t>(p) % alignof(T) != 0) return fail<T>();
    at_ += std::size_t{count} * sizeof(T);
    // The bytes were written into malloc'd memory by memcpy, which creates the T objects there
    // (C++20 implicit object creation); aligned as checked.
    return const_cast<T*>(reinterpret_cast<const T*>(p));
  }

 private:
  template <typename T>
  T* fail() {
    ok_ = false;
    return nullptr;
  }
  bool align(std::size_t a) {
    const std::size_t pad = (a - at_ % a) % a;
    if (!room(pad)) return false;
    at_ += pad;
    return true;
  }
  bool room(std::size_t n) {
    if (ok_ && n <= d_.size() - at_) return true;
    ok_ = false;
    return false;
  }
  std::span<const unsigned char> d_;
  std::size_t at_ = 0;
  bool ok_ = true;
};

}  // namespace

bool view_episode_cdr(std::span<const unsigned char> cdr, activesense_msg_EpisodeResult& out) {
  CdrReader r(cdr);
  out = {};
  // The IDL's field order (proto/activesense.idl).
  out.experiment_id = r.string();
  out.episode_index = r.scalar<std::uint64_t>();
  out.worker_id = r.string();
  out.policy_version = r.scalar<std::int64_t>();
  out.seed = r.scalar<std::uint64_t>();
  out.outcome = r.scalar<std::uint8_t>();
  out.miss_distance_cm = r.scalar<double>();
  out.total_return = r.scalar<double>();
  out.duration_s = r.scalar<double>();
  out.state_width = r.scalar<std::uint32_t>();
  out.states._buffer = r.sequence<double>(out.states._length);
  out.actions._buffer = r.sequence<std::uint8_t>(out.actions._length);
  out.rewards._buffer = r.sequence<double>(out.rewards._length);
  out.task = r.scalar<std::uint32_t>();
  out.states._maximum = out.states._length;
  out.actions._maximum = out.actions._length;
  out.rewards._maximum = out.rewards._length;
  return r.at_end();
}

EpisodeView view_of(const EpisodeMessage& m) {
  const auto& g = m.msg;
  return {{m.experiment_id, g.episode_index, m.worker_id, g.policy_version, g.seed, g.outcome,
           g.miss_distance_cm, g.total_return, g.duration_s, g.task},
          m.states,
          m.actions,
          m.rewards};
}

Episode to_episode(const EpisodeView& v) {
  auto id = ExperimentId::parse(v.facts.experiment_id);  // checked when v was decoded
  Episode e{std::move(id.value()),
            v.facts.episode_index,
            std::string(v.facts.worker_id),
            v.facts.policy_version,
            v.facts.seed,
            v.facts.outcome,
            v.facts.miss_distance_cm,
            v.facts.total_return,
            v.facts.duration_s,
            {},
            {},
            {},
            v.facts.task};
  if (v.states.empty()) return e;  // facts only
  e.states.reserve(v.transitions() + 1);
  for (std::size_t t = 0; t <= v.transitions(); ++t) e.states.push_back(v.state(t));
  for (std::size_t t = 0; t < v.transitions(); ++t) e.actions.push_back(v.action(t));
  e.rewards.assign(v.rewards.begin(), v.rewards.end());
  return e;
}

// ---- BatchReport

activesense_msg_BatchReport to_message(const BatchReport& r) {
  activesense_msg_BatchReport m{};
  m.experiment_id = borrow_string(r.experiment.str());
  m.batch = r.batch;
  m.report_json = borrow_string(r.report_json);
  m.learner_id = borrow_string(r.learner_id);
  m.attempt = r.attempt;
  m.policy_json = borrow_string(r.policy_json);
  m.warm_start_json = borrow_string(r.warm_start_json);
  return m;
}

Result<BatchReport> decode_batch_report(const activesense_msg_BatchReport& m) {
  auto id = id_field(m.experiment_id, "experiment_id");
  if (!id) return id.error_value("BatchReport: ");
  if (m.batch < 0)
    return invalid("BatchReport: batch must be >= 0, got " + std::to_string(m.batch));
  auto report = text_field(m.report_json, "report_json", kMaxReportBytes);
  if (!report) return report.error_value("BatchReport: ");
  auto learner = process_id_field(m.learner_id, "learner_id");
  if (!learner) return learner.error_value("BatchReport: ");
  if (Status s = attempt_ok(m.attempt, "BatchReport: "); !s) return s.error_value();
  auto policy = text_field(m.policy_json, "policy_json", kMaxPolicyBytes);
  if (!policy) return policy.error_value("BatchReport: ");
  auto version = check_policy_json(policy.value(), id.value(), m.batch);
  if (!version) return version.error_value("BatchReport: ");
  auto warm = text_field(m.warm_start_json, "warm_start_json", kMaxWarmStartBytes);
  if (!warm) return warm.error_value("BatchReport: ");
  BatchReport r{std::move(id.value()),        m.batch,   std::string(report.value()),
                std::string(learner.value()), m.attempt, std::string(policy.value()),
                std::string(warm.value())};
  r.policy_version = version.value();
  return r;
}

// ---- ExperimentStatus

activesense_msg_ExperimentStatus to_message(const ExperimentStatus& s) {
  activesense_msg_ExperimentStatus m{};
  m.experiment_id = borrow_string(s.experiment.str());
  m.state = borrow_string(state_name(s.state).data());  // names are NUL-terminated literals
  m.batches_done = s.batches_done;
  m.batches_total = s.batches_total;
  m.policy_version = s.policy_version;
  m.episodes_stored = s.episodes_stored;
  m.rejected_samples = s.rejected_samples;
  m.error = borrow_string(s.error);
  m.learner_id = borrow_string(s.learner_id);
  m.attempt = s.attempt;
  m.phase = borrow_string(phase_name(s.phase).data());  // names are NUL-terminated literals
  m.phase_episodes_done = s.phase_episodes_done;
  m.phase_episodes_total = s.phase_episodes_total;
  m.unordered_samples = s.unordered_samples;
  return m;
}

Result<ExperimentStatus> decode_status(const activesense_msg_ExperimentStatus& m) {
  constexpr const char* kWhat = "ExperimentStatus: ";
  auto id = id_field(m.experiment_id, "experiment_id");
  if (!id) return id.error_value(kWhat);
  auto state_text = text_field(m.state, "state", 32);
  if (!state_text) return state_text.error_value(kWhat);
  const auto state = parse_state(state_text.value());
  if (!state)
    return invalid(std::string(kWhat) + "state '" + std::string(state_text.value()) +
                   "' is not one of PENDING, RUNNING, SUCCEEDED, FAILED, STOPPED");
  if (m.batches_done < 0 || m.batches_total < 0 || m.batches_done > m.batches_total)
    return invalid(std::string(kWhat) + "batches_done " + std::to_string(m.batches_done) +
                   " and batches_total " + std::to_string(m.batches_total) +
                   " must satisfy 0 <= done <= total");
  if (m.policy_version < 0)
    return invalid(std::string(kWhat) + "policy_version must be >= 0, got " +
                   std::to_string(m.policy_version));
  auto error = text_field(m.error, "error", kMaxErrorBytes);
  if (!error) return error.error_value(kWhat);
  auto learner = text_field(m.learner_id, "learner_id", kMaxProcessIdLength);
  if (!learner) return learner.error_value(kWhat);
  if (!learner->empty()) {
    if (Status s = check_process_id(learner.value(), "learner_id"); !s) return s.error_value(kWhat);
    if (Status s = attempt_ok(m.attempt, kWhat); !s) return s.error_value();
  } else if (m.attempt != 0) {
    return invalid(std::string(kWhat) + "attempt " + std::to_string(m.attempt) +
                   " names no learner (learner_id is empty; attempt must be 0)");
  }
  auto phase_text = text_field(m.phase, "phase", 32);
  if (!phase_text) return phase_text.error_value(kWhat);
  const auto phase = parse_phase(phase_text.value());
  if (!phase)
    return invalid(std::string(kWhat) + "phase '" + std::string(phase_text.value()) +
                   "' is not one of training, tuning, evaluation, done");
  // The API stores the counts as SQLite integers (int64): beyond, they would turn negative.
  constexpr auto kMaxCount = static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max());
  for (const auto& [name, value] :
       {std::pair<const char*, std::uint64_t>{"episodes_stored", m.episodes_stored},
        {"rejected_samples", m.rejected_samples},
        {"unordered_samples", m.unordered_samples},
        {"phase_episodes_total", m.phase_episodes_total}})
    if (value > kMaxCount)
      return invalid(std::string(kWhat) + name + " " + std::to_string(value) +
                     " is beyond 2^63 - 1");
  if (m.phase_episodes_done > m.phase_episodes_total)
    return invalid(std::string(kWhat) + "phase_episodes_done " +
                   std::to_string(m.phase_episodes_done) + " is beyond phase_episodes_total " +
                   std::to_string(m.phase_episodes_total));
  return ExperimentStatus{std::move(id.value()),
                          *state,
                          m.batches_done,
                          m.batches_total,
                          m.policy_version,
                          m.episodes_stored,
                          m.rejected_samples,
                          std::string(error.value()),
                          std::string(learner.value()),
                          m.attempt,
                          *phase,
                          m.phase_episodes_done,
                          m.phase_episodes_total,
                          m.unordered_samples};
}

std::optional<activesense_msg_ExperimentStatus> to_message(const Refusal& r) {
  if (r.id_as_sent.size() > kMaxRefusedIdBytes) return std::nullopt;
  activesense_msg_ExperimentStatus m{};
  m.experiment_id = borrow_string(r.id_as_sent);
  m.state = borrow_string(state_name(ExperimentState::kFailed).data());
  m.error = borrow_string(r.error);
  m.learner_id = borrow_string("");
  m.phase = borrow_string(phase_name(Phase::kDone).data());
  return m;
}

std::string id_as_sent(const activesense_msg_Experiment& m) {
  if (m.experiment_id == nullptr) return "";
  return std::string(m.experiment_id, ::strnlen(m.experiment_id, kMaxRefusedIdBytes + 1));
}

// ---- Evaluation

activesense_msg_Evaluation to_message(const Evaluation& e) {
  activesense_msg_Evaluation m{};
  m.experiment_id = borrow_string(e.experiment.str());
  m.learner_id = borrow_string(e.learner_id);
  m.attempt = e.attempt;
  m.results_json = borrow_string(e.results_json);
  return m;
}

Result<Evaluation> decode_evaluation(const activesense_msg_Evaluation& m) {
  constexpr const char* kWhat = "Evaluation: ";
  auto id = id_field(m.experiment_id, "experiment_id");
  if (!id) return id.error_value(kWhat);
  auto learner = process_id_field(m.learner_id, "learner_id");
  if (!learner) return learner.error_value(kWhat);
  if (Status s = attempt_ok(m.attempt, kWhat); !s) return s.error_value();
  auto results = text_field(m.results_json, "results_json", kMaxResultsBytes);
  if (!results) return results.error_value(kWhat);
  const auto j = nlohmann::json::parse(results.value(), nullptr, false);
  if (j.is_discarded() || !j.is_object())
    return invalid(std::string(kWhat) + "results_json is not a JSON object");
  return Evaluation{std::move(id.value()), std::string(learner.value()), m.attempt,
                    std::string(results.value())};
}

// ---- Ack

activesense_msg_Ack to_message(const Ack& a) {
  activesense_msg_Ack m{};
  m.experiment_id = borrow_string(a.experiment.str());
  m.batches_stored = a.batches_stored;
  m.evaluation_stored = a.evaluation_stored;
  return m;
}

Result<Ack> decode_ack(const activesense_msg_Ack& m) {
  auto id = id_field(m.experiment_id, "experiment_id");
  if (!id) return id.error_value("Ack: ");
  if (m.batches_stored < 0)
    return invalid("Ack: batches_stored must be >= 0, got " + std::to_string(m.batches_stored));
  return Ack{std::move(id.value()), m.batches_stored, m.evaluation_stored};
}

// ---- Heartbeat

activesense_msg_Heartbeat to_message(const Heartbeat& h) {
  activesense_msg_Heartbeat m{};
  m.process_id = borrow_string(h.process_id);
  m.role = borrow_string(h.role == Role::kWorker ? "worker" : "learner");
  m.sequence_number = h.sequence_number;
  m.episodes_done = h.episodes_done;
  return m;
}

Result<Heartbeat> decode_heartbeat(const activesense_msg_Heartbeat& m) {
  auto id = process_id_field(m.process_id, "process_id");
  if (!id) return id.error_value("Heartbeat: ");
  auto role = text_field(m.role, "role", 16);
  if (!role) return role.error_value("Heartbeat: ");
  Role r;
  if (role.value() == "worker")
    r = Role::kWorker;
  else if (role.value() == "learner")
    r = Role::kLearner;
  else
    return invalid("Heartbeat: role '" + std::string(role.value()) + "' is not worker or learner");
  return Heartbeat{std::string(id.value()), r, m.sequence_number, m.episodes_done};
}

}  // namespace activesense::wire
