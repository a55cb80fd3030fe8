// libFuzzer target: every DDS message decoder of the wire contract (the learner's checks of
// episodes and heartbeats, the worker's of orders and policies, the API's of statuses, reports,
// evaluations and acks). Cyclone hands a receiver a well-formed C struct (strings NUL-terminated,
// sequences with their lengths), so the fuzzer builds such structs with arbitrary contents: the
// first byte picks the message, the rest fills its fields in declaration order. The learner reads
// episodes from their CDR in place (wire::view_episode_cdr): that reader gets raw bytes.
#include <fuzzer/FuzzedDataProvider.h>

#include <cstdint>
#include <cstring>
#include <deque>
#include <span>
#include <string>
#include <vector>

#include "wire/messages.hpp"

namespace {

// Owns what the struct's pointers point to, for the length of one input.
class Filler {
 public:
  Filler(const std::uint8_t* data, std::size_t size) : in_(data, size) {}
  std::vector<std::uint8_t> rest() { return in_.ConsumeRemainingBytes<std::uint8_t>(); }

  std::uint8_t selector() { return in_.ConsumeIntegral<std::uint8_t>(); }
  char* str() {
    // Cyclone's strings stop at the first NUL; c_str() does the same here.
    strings_.push_back(in_.ConsumeRandomLengthString(1 << 16));
    return strings_.back().data();
  }
  template <typename T>
  T num() {
    if constexpr (std::is_same_v<T, bool>)
      return in_.ConsumeBool();
    else if constexpr (std::is_floating_point_v<T>)
      return in_.ConsumeFloatingPoint<T>();
    else
      return in_.ConsumeIntegral<T>();
  }
  // A sequence: a length byte-or-two, then the elements (short when the input runs out).
  template <typename Seq, typename T>
  void seq(Seq& s) {
    const auto n = in_.ConsumeIntegralInRange<std::uint32_t>(0, 4096);
    auto& v = buffers<T>().emplace_back();
    for (std::uint32_t i = 0; i < n && in_.remaining_bytes() > 0; ++i) v.push_back(num<T>());
    s._buffer = v.data();
    s._length = static_cast<std::uint32_t>(v.size());
    s._maximum = s._length;
    s._release = false;
  }
  void strings(dds_sequence_string& s) {
    const auto n = in_.ConsumeIntegralInRange<std::uint32_t>(0, 16);
    auto& v = pointers_.emplace_back();
    for (std::uint32_t i = 0; i < n; ++i) v.push_back(str());
    s._buffer = v.data();
    s._length = static_cast<std::uint32_t>(v.size());
    s._maximum = s._length;
    s._release = false;
  }

 private:
  template <typename T>
  std::deque<std::vector<T>>& buffers() {
    if constexpr (std::is_same_v<T, double>)
      return doubles_;
    else if constexpr (std::is_same_v<T, std::uint8_t>)
      return octets_;
    else
      return u64s_;
  }
  FuzzedDataProvider in_;
  std::deque<std::string> strings_;
  std::deque<std::vector<char*>> pointers_;
  std::deque<std::vector<double>> doubles_;
  std::deque<std::vector<std::uint8_t>> octets_;
  std::deque<std::vector<std::uint64_t>> u64s_;
};

void experiment(Filler& f) {
  activesense_msg_Experiment m{};
  m.experiment_id = f.str();
  m.config_json = f.str();
  m.warm_start_json = f.str();
  m.learner_id = f.str();
  m.attempt = f.num<std::int32_t>();
  m.state = f.str();
  (void)activesense::wire::decode_experiment(m);
}

void work_order(Filler& f) {
  activesense_msg_WorkOrder m{};
  m.experiment_id = f.str();
  m.worker_id = f.str();
  m.order_id = f.num<std::uint64_t>();
  m.policy_version = f.num<std::int64_t>();
  m.config_json = f.str();
  f.seq<dds_sequence_unsigned_long_long, std::uint64_t>(m.episode_indices);
  m.task_json = f.str();
  (void)activesense::wire::decode_work_order(m);
}

void policy(Filler& f) {
  activesense_msg_Policy m{};
  m.experiment_id = f.str();
  m.version = f.num<std::int64_t>();
  m.epsilon = f.num<double>();
  f.strings(m.actions);
  auto& b = m.basis;
  b.id = f.str();
  b.opponent = f.num<bool>();
  b.held_block = f.num<bool>();
  b.entropy_squares = f.num<bool>();
  b.distance_intervals = f.num<std::uint32_t>();
  f.seq<dds_sequence_double, double>(b.tiling_one_edges_cm);
  f.seq<dds_sequence_double, double>(b.tiling_two_edges_cm);
  for (double* d : {&b.tiling_weight, &b.ball_bearing_scale, &b.robot_entropy_scale,
                    &b.ball_entropy_scale, &b.goal_bearing_entropy_scale, &b.pan_distance_scale,
                    &b.ball_speed_scale, &b.opponent_distance_scale})
    *d = f.num<double>();
  b.size = f.num<std::uint32_t>();
  f.seq<dds_sequence_double, double>(m.weights);
  (void)activesense::wire::decode_policy(m);
}

void episode(Filler& f) {
  activesense_msg_EpisodeResult m{};
  m.experiment_id = f.str();
  m.episode_index = f.num<std::uint64_t>();
  m.worker_id = f.str();
  m.policy_version = f.num<std::int64_t>();
  m.seed = f.num<std::uint64_t>();
  m.outcome = f.num<std::uint8_t>();
  m.miss_distance_cm = f.num<double>();
  m.total_return = f.num<double>();
  m.duration_s = f.num<double>();
  m.state_width = f.num<std::uint32_t>();
  f.seq<dds_sequence_double, double>(m.states);
  f.seq<dds_sequence_octet, std::uint8_t>(m.actions);
  f.seq<dds_sequence_double, double>(m.rewards);
  m.task = f.num<std::uint32_t>();
  auto v = activesense::wire::decode_episode(m);
  if (v) (void)activesense::wire::to_episode(v.value());  // what the learner does with it
}

// The learner's in-place reading of a received episode's CDR (what follows the encapsulation
// header), then the checks: the rest of the input as the bytes, 8-byte aligned as Cyclone's are.
// The fuzzed bytes are not first validated as Cyclone validates a received sample.
void episode_cdr(Filler& f) {
  const std::vector<std::uint8_t> in = f.rest();
  std::vector<double> aligned(in.size() / sizeof(double) + 1);
  if (!in.empty()) std::memcpy(aligned.data(), in.data(), in.size());
  const std::span<const unsigned char> cdr(reinterpret_cast<const unsigned char*>(aligned.data()),
                                           in.size());
  activesense_msg_EpisodeResult m{};
  if (!activesense::wire::view_episode_cdr(cdr, m)) return;
  auto v = activesense::wire::decode_episode(m);
  if (v) (void)activesense::wire::to_episode(v.value());
}

void batch_report(Filler& f) {
  activesense_msg_BatchReport m{};
  m.experiment_id = f.str();
  m.batch = f.num<std::int32_t>();
  m.report_json = f.str();
  m.learner_id = f.str();
  m.attempt = f.num<std::int32_t>();
  m.policy_json = f.str();
  m.warm_start_json = f.str();
  (void)activesense::wire::decode_batch_report(m);
}

void status(Filler& f) {
  activesense_msg_ExperimentStatus m{};
  m.experiment_id = f.str();
  m.state = f.str();
  m.batches_done = f.num<std::int32_t>();
  m.batches_total = f.num<std::int32_t>();
  m.policy_version = f.num<std::int64_t>();
  m.episodes_stored = f.num<std::uint64_t>();
  m.rejected_samples = f.num<std::uint64_t>();
  m.error = f.str();
  m.learner_id = f.str();
  m.attempt = f.num<std::int32_t>();
  m.phase = f.str();
  m.phase_episodes_done = f.num<std::uint64_t>();
  m.phase_episodes_total = f.num<std::uint64_t>();
  m.unordered_samples = f.num<std::uint64_t>();
  (void)activesense::wire::decode_status(m);
}

void evaluation(Filler& f) {
  activesense_msg_Evaluation m{};
  m.experiment_id = f.str();
  m.learner_id = f.str();
  m.attempt = f.num<std::int32_t>();
  m.results_json = f.str();
  (void)activesense::wire::decode_evaluation(m);
}

void ack(Filler& f) {
  activesense_msg_Ack m{};
  m.experiment_id = f.str();
  m.batches_stored = f.num<std::int32_t>();
  m.evaluation_stored = f.num<bool>();
  (void)activesense::wire::decode_ack(m);
}

void heartbeat(Filler& f) {
  activesense_msg_Heartbeat m{};
  m.process_id = f.str();
  m.role = f.str();
  m.sequence_number = f.num<std::uint64_t>();
  m.episodes_done = f.num<std::uint64_t>();
  (void)activesense::wire::decode_heartbeat(m);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  Filler f(data, size);
  switch (f.selector() % 10) {
    case 0:
      experiment(f);
      break;
    case 1:
      work_order(f);
      break;
    case 2:
      policy(f);
      break;
    case 3:
      episode(f);
      break;
    case 4:
      batch_report(f);
      break;
    case 5:
      status(f);
      break;
    case 6:
      evaluation(f);
      break;
    case 7:
      ack(f);
      break;
    case 8:
      episode_cdr(f);
      break;
    default:
      heartbeat(f);
      break;
  }
  return 0;
}
