// The wire contract without DDS: every message round-trips through its C type, and each decode
// refuses the malformed forms of its message with an error naming the field. Episodes: one valid
// encoded episode, and for every check decode_episode performs a copy that breaks only that
// check. Policies: for every basis option (and tilings and scales off their defaults) the decoded
// policy acts as the original and as the policy file a robot reads.
#include "wire/messages.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <span>
#include <vector>

#include "dds/dds.hpp"
#include <dds/ddsi/ddsi_cdrstream.h>
#include "policy/policy_file.hpp"
#include "random/rng.hpp"

namespace activesense::wire {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

ExperimentId id(const char* s) { return ExperimentId::parse(s).value(); }

// A plausible state at time t: distances spanning every tiling interval, the ball held late.
AugmentedState state_at(int t) {
  AugmentedState s;
  s.ball_distance_cm = 80.0 - 7.5 * t;
  s.ball_bearing_rad = 0.3 - 0.1 * t;
  s.goal_bearing_rad = -0.2 + 0.05 * t;
  s.robot_entropy = 6.0 + 0.1 * t;
  s.ball_entropy = 5.0 - 0.2 * t;
  s.goal_bearing_entropy = 0.5 + 0.3 * t;
  s.pan_rad = 0.1 * t;
  for (int a = 0; a < kSensingActionCount; ++a) s.target_pan_rad[a] = -1.2 + 0.3 * a + 0.01 * t;
  s.ball_speed_cm_s = 20.0 * t;
  s.opponent_distance_cm = 150.0 - t;
  s.opponent_free_distance_cm = 40.0 + t;
  s.ball_held = t >= 8;
  return s;
}

Episode valid_episode() {
  Episode e{id("exp-1"), 42, "worker-7", 3, 123456789, kOutcomeMiss, 12.5, 0.0, 4.5, {}, {}, {}};
  for (int t = 0; t <= 9; ++t) e.states.push_back(state_at(t));
  for (int t = 0; t < 9; ++t) {
    e.actions.push_back(action_at(t % kSensingActionCount));
    e.rewards.push_back(t < 8 ? -0.05 : 1.1);
    e.total_return += e.rewards.back();
  }
  return e;
}

TEST(WireEpisode, RoundTripsWithoutCopyingTheArrays) {
  const Episode e = valid_episode();
  EpisodeMessage m;
  encode_episode(e, m);
  auto v = decode_episode(m.msg);
  ASSERT_TRUE(v) << v.error();
  // The view points into the received sample: decoding copied nothing.
  EXPECT_EQ(v->states.data(), m.msg.states._buffer);
  EXPECT_EQ(v->actions.data(), m.msg.actions._buffer);
  EXPECT_EQ(v->rewards.data(), m.msg.rewards._buffer);
  const Episode back = to_episode(v.value());
  EXPECT_EQ(back.experiment, e.experiment);
  EXPECT_EQ(back.episode_index, 42u);
  EXPECT_EQ(back.worker_id, "worker-7");
  EXPECT_EQ(back.policy_version, 3);
  EXPECT_EQ(back.seed, 123456789u);
  EXPECT_EQ(back.outcome, kOutcomeMiss);
  EXPECT_EQ(back.miss_distance_cm, 12.5);
  EXPECT_EQ(back.total_return, e.total_return);
  EXPECT_EQ(back.duration_s, 4.5);
  ASSERT_EQ(back.states.size(), e.states.size());
  for (std::size_t t = 0; t < e.states.size(); ++t) {
    double a[kStateWidth], b[kStateWidth];
    flatten_state(e.states[t], a);
    flatten_state(back.states[t], b);
    for (int k = 0; k < kStateWidth; ++k) EXPECT_EQ(a[k], b[k]) << "state " << t << " value " << k;
  }
  EXPECT_EQ(back.actions, e.actions);
  EXPECT_EQ(back.rewards, e.rewards);
}

TEST(WireEpisode, AnEvaluationEpisodeTravelsAsItsFactsAlone) {
  Episode e = valid_episode();
  e.task = 3;
  EpisodeMessage m;
  encode_episode(e, m);
  auto full = decode_episode(m.msg);
  ASSERT_TRUE(full) << full.error();
  EXPECT_EQ(full->facts.task, 3u);
  EXPECT_EQ(to_episode(full.value()).task, 3u);
  // Without transitions: only for task >= 1, and then without states or rewards.
  Episode facts = e;
  facts.states.clear();
  facts.actions.clear();
  facts.rewards.clear();
  encode_episode(facts, m);
  auto v = decode_episode(m.msg);
  ASSERT_TRUE(v) << v.error();
  EXPECT_EQ(v->transitions(), 0u);
  EXPECT_EQ(v->facts.task, 3u);
  EXPECT_EQ(v->facts.total_return, e.total_return);
  EXPECT_EQ(v->facts.seed, e.seed);
  const Episode back = to_episode(v.value());
  EXPECT_TRUE(back.states.empty());
  EXPECT_EQ(back.task, 3u);
  m.msg.task = 0;
  auto training = decode_episode(m.msg);
  ASSERT_FALSE(training);
  EXPECT_NE(training.error().find("a training episode (task 0) needs at least one transition"),
            std::string::npos)
      << training.error();
  // Zero transitions with a stray state or reward is refused.
  std::vector<double> one_state(kStateWidth, 0.0), one_reward(1, 0.0);
  encode_episode(facts, m);
  m.msg.states = dds::borrow_sequence<dds_sequence_double>(one_state);
  auto stray = decode_episode(m.msg);
  ASSERT_FALSE(stray);
  EXPECT_NE(stray.error().find("carries no states and no rewards, got 20 state values"),
            std::string::npos)
      << stray.error();
  encode_episode(facts, m);
  m.msg.rewards = dds::borrow_sequence<dds_sequence_double>(one_reward);
  EXPECT_FALSE(decode_episode(m.msg));
}

TEST(WireEpisode, AMissThatNeverReachedTheGoalLineTravels) {
  Episode e = valid_episode();
  e.miss_distance_cm = kInf;  // as EpisodeResult records it
  EpisodeMessage m;
  encode_episode(e, m);
  auto v = decode_episode(m.msg);
  ASSERT_TRUE(v) << v.error();
  EXPECT_TRUE(std::isinf(v->facts.miss_distance_cm));
}

// One check of decode_episode: what breaks it (and nothing else), and what the error must name.
struct EpisodeSpoil {
  const char* check;
  std::function<void(EpisodeMessage&)> spoil;
  const char* named;
};

TEST(WireEpisode, EachCheckRejectsAnEpisodeThatBreaksOnlyIt) {
  const Episode base = valid_episode();
  static std::string long_id(65, 'a'), long_worker(129, 'w');
  static std::vector<std::uint8_t> no_actions;
  const std::vector<EpisodeSpoil> spoils = {
      {"experiment id present", [](auto& m) { m.msg.experiment_id = nullptr; },
       "experiment_id is missing"},
      {"experiment id not empty", [](auto& m) { m.msg.experiment_id = dds::borrow_string(""); },
       "experiment_id must not be empty"},
      {"experiment id no path", [](auto& m) { m.msg.experiment_id = dds::borrow_string("../x"); },
       "experiment_id must start with"},
      {"experiment id absolute",
       [](auto& m) { m.msg.experiment_id = dds::borrow_string("/etc/x"); }, "experiment_id"},
      {"experiment id length", [](auto& m) { m.msg.experiment_id = dds::borrow_string(long_id); },
       "experiment_id is longer than 64"},
      {"worker id present", [](auto& m) { m.msg.worker_id = nullptr; }, "worker_id is missing"},
      {"worker id characters", [](auto& m) { m.msg.worker_id = dds::borrow_string("w*1"); },
       "worker_id may hold only"},
      {"worker id length", [](auto& m) { m.msg.worker_id = dds::borrow_string(long_worker); },
       "worker_id is longer than 128"},
      {"episode index range", [](auto& m) { m.msg.episode_index = kMaxEpisodeIndex + 1; },
       "episode_index 1099511627776"},
      {"policy version", [](auto& m) { m.msg.policy_version = -1; }, "policy_version must be >= 0"},
      {"outcome code", [](auto& m) { m.msg.outcome = kOutcomeCodes; }, "outcome 5"},
      {"miss distance NaN", [](auto& m) { m.msg.miss_distance_cm = kNaN; }, "miss_distance_cm"},
      {"miss distance sign", [](auto& m) { m.msg.miss_distance_cm = -1.0; }, "miss_distance_cm"},
      {"miss distance without a miss",
       [](auto& m) { m.msg.outcome = 0; },  // a goal with the miss's 12.5 cm
       "miss_distance_cm 12.5 must be 0 unless"},
      {"total return NaN", [](auto& m) { m.msg.total_return = kNaN; }, "total_return"},
      {"total return inf", [](auto& m) { m.msg.total_return = -kInf; }, "total_return"},
      {"duration finite", [](auto& m) { m.msg.duration_s = kInf; }, "duration_s"},
      {"duration sign", [](auto& m) { m.msg.duration_s = -0.5; }, "duration_s"},
      {"state width", [](auto& m) { m.msg.state_width = 7; }, "state_width 7"},
      {"a transition", [](auto& m) { m.msg.actions._length = 0; }, "at least one transition"},
      {"a transition, task 0 only",
       [](auto& m) {
         m.msg.task = 1;
         m.msg.actions._length = 0;
       },
       "carries no states and no rewards"},
      {"transition bound",
       [](auto& m) { m.msg.actions._length = static_cast<std::uint32_t>(kMaxTransitions + 1); },
       "at most 1048576"},
      {"rewards per action", [](auto& m) { m.msg.rewards._length -= 1; }, "rewards holds 8"},
      {"states per transition", [](auto& m) { m.msg.states._length -= kStateWidth; },
       "states holds 180"},
      {"sequence data", [](auto& m) { m.msg.rewards._buffer = nullptr; }, "no data"},
      {"states NaN", [](auto& m) { m.states[kStateWidth + 3] = kNaN; },
       "robot_entropy of state 1 is not finite"},
      {"states inf", [](auto& m) { m.states[9 * kStateWidth + 17] = kInf; },
       "opponent_distance_cm of state 9 is not finite"},
      {"ball distance sign", [](auto& m) { m.states[2 * kStateWidth] = -1.0; },
       "ball_distance_cm of state 2 is negative"},
      {"ball held flag", [](auto& m) { m.states[4 * kStateWidth + 19] = 0.5; },
       "ball_held of state 4 must be 0 or 1"},
      {"action index", [](auto& m) { m.actions[5] = kSensingActionCount; },
       "actions[5] = 9 is not a sensing action"},
      {"rewards NaN", [](auto& m) { m.rewards[6] = kNaN; }, "rewards[6] is not finite"},
      // The finiteness test reads the exponent bits: a NaN with its sign bit set, the infinities
      // of either sign, and the last value of each array (after any block the compiler made).
      {"states negative NaN", [](auto& m) { m.states[5] = -kNaN; },
       "goal_bearing_entropy of state 0 is not finite"},
      {"states -inf, last value", [](auto& m) { m.states.back() = -kInf; },
       "ball_held of state 9 is not finite"},
      {"rewards inf, last value", [](auto& m) { m.rewards.back() = kInf; },
       "rewards[8] is not finite"},
  };
  for (const auto& s : spoils) {
    EpisodeMessage m;
    encode_episode(base, m);
    ASSERT_TRUE(decode_episode(m.msg)) << "the base must pass (" << s.check << ")";
    s.spoil(m);
    auto v = decode_episode(m.msg);
    ASSERT_FALSE(v) << s.check << ": accepted";
    EXPECT_EQ(v.kind(), ErrorKind::kInvalidArgument) << s.check;
    EXPECT_NE(v.error().find(s.named), std::string::npos)
        << s.check << ": '" << v.error() << "' does not name '" << s.named << "'";
    EXPECT_EQ(v.error().rfind("EpisodeResult: ", 0), 0u) << v.error();
  }
}

TEST(WireEpisode, TheLargestAndSmallestFiniteValuesPass) {
  // The boundary of the finiteness test: DBL_MAX of either sign, the smallest subnormal, -0.
  EpisodeMessage m;
  encode_episode(valid_episode(), m);
  constexpr double kMax = std::numeric_limits<double>::max();
  constexpr double kTiny = std::numeric_limits<double>::denorm_min();
  const double extremes[] = {kMax, -kMax, kTiny, -kTiny, -0.0};
  for (std::size_t i = 0; i < m.states.size(); ++i) {
    const std::size_t field = i % kStateWidth;
    if (field == 0)
      m.states[i] = i % 2 ? kMax : -0.0;  // ball_distance_cm: >= 0 only
    else if (field != 19)
      m.states[i] = extremes[i % 5];  // ball_held stays 0 or 1
  }
  for (std::size_t i = 0; i < m.rewards.size(); ++i) m.rewards[i] = extremes[i % 5];
  auto v = decode_episode(m.msg);
  ASSERT_TRUE(v) << v.error();
  EXPECT_EQ(v->states.data(), m.states.data());
}

// ---- An episode read in place from its CDR (the learner's receive path)

// XCDR1 in this machine's byte order, as Cyclone keeps a received sample (the data after the
// encapsulation header): alignment relative to the start, 8 at most; a sequence of no elements
// has no padding after its length. Checked against Cyclone's own serialisation below
// (CyclonesOwnSerialisationIsReadInPlace) and in tests/services/inbox_test.cpp.
class Xcdr1 {
 public:
  template <typename T>
  void put(T v) {
    pad(sizeof(T));
    const auto* b = reinterpret_cast<const unsigned char*>(&v);
    bytes.insert(bytes.end(), b, b + sizeof(T));
  }
  void string(const char* s) {
    const auto n = static_cast<std::uint32_t>(std::strlen(s) + 1);
    put(n);
    bytes.insert(bytes.end(), s, s + n);
  }
  template <typename T, typename Seq>
  void sequence(const Seq& q) {
    put(q._length);
    if (q._length == 0) return;
    pad(sizeof(T));
    const auto* b = reinterpret_cast<const unsigned char*>(q._buffer);
    bytes.insert(bytes.end(), b, b + q._length * sizeof(T));
  }
  void pad(std::size_t a) {
    while (bytes.size() % a != 0) bytes.push_back(0);
  }
  std::vector<unsigned char> bytes;
};

std::vector<unsigned char> xcdr1(const activesense_msg_EpisodeResult& m) {
  Xcdr1 w;
  w.string(m.experiment_id);
  w.put(m.episode_index);
  w.string(m.worker_id);
  w.put(m.policy_version);
  w.put(m.seed);
  w.put(m.outcome);
  w.put(m.miss_distance_cm);
  w.put(m.total_return);
  w.put(m.duration_s);
  w.put(m.state_width);
  w.sequence<double>(m.states);
  w.sequence<std::uint8_t>(m.actions);
  w.sequence<double>(m.rewards);
  w.put(m.task);
  return w.bytes;
}

// The bytes at an 8-byte aligned address, or `shift` bytes past one.
struct Placed {
  Placed(const std::vector<unsigned char>& b, std::size_t shift) : store(b.size() / 8 + 2) {
    auto* at = reinterpret_cast<unsigned char*>(store.data()) + shift;
    if (!b.empty()) std::memcpy(at, b.data(), b.size());
    bytes = {at, b.size()};
  }
  std::vector<double> store;
  std::span<const unsigned char> bytes;
};

TEST(WireEpisodeCdr, ReadsInPlaceWhatDecodeEpisodeReadsFromTheSample) {
  EpisodeMessage m;
  encode_episode(valid_episode(), m);
  Episode facts_only = valid_episode();
  facts_only.task = 2;
  facts_only.states.clear();
  facts_only.actions.clear();
  facts_only.rewards.clear();
  EpisodeMessage e;
  encode_episode(facts_only, e);
  for (const EpisodeMessage* sent : {&m, &e}) {
    const Placed p(xcdr1(sent->msg), 0);
    activesense_msg_EpisodeResult view;
    ASSERT_TRUE(view_episode_cdr(p.bytes, view));
    const auto a = decode_episode(view);
    const auto b = decode_episode(sent->msg);
    ASSERT_TRUE(a && b) << (a ? b.error() : a.error());
    EXPECT_EQ(a->facts.experiment_id, b->facts.experiment_id);
    EXPECT_EQ(a->facts.worker_id, b->facts.worker_id);
    EXPECT_EQ(a->facts.episode_index, b->facts.episode_index);
    EXPECT_EQ(a->facts.policy_version, b->facts.policy_version);
    EXPECT_EQ(a->facts.seed, b->facts.seed);
    EXPECT_EQ(a->facts.outcome, b->facts.outcome);
    EXPECT_EQ(a->facts.miss_distance_cm, b->facts.miss_distance_cm);
    EXPECT_EQ(a->facts.total_return, b->facts.total_return);
    EXPECT_EQ(a->facts.duration_s, b->facts.duration_s);
    EXPECT_EQ(a->facts.task, b->facts.task);
    ASSERT_EQ(a->states.size(), b->states.size());
    ASSERT_EQ(a->actions.size(), b->actions.size());
    ASSERT_EQ(a->rewards.size(), b->rewards.size());
    if (!a->states.empty()) {
      EXPECT_EQ(std::memcmp(a->states.data(), b->states.data(), b->states.size_bytes()), 0);
      EXPECT_EQ(std::memcmp(a->actions.data(), b->actions.data(), b->actions.size_bytes()), 0);
      EXPECT_EQ(std::memcmp(a->rewards.data(), b->rewards.data(), b->rewards.size_bytes()), 0);
      // In place: the views point into the bytes, no copy.
      const auto* first = p.bytes.data();
      const auto* states = reinterpret_cast<const unsigned char*>(a->states.data());
      EXPECT_TRUE(states > first && states < first + p.bytes.size());
    }
    // Up to three bytes of zero padding after the last field are XCDR1's; more is not.
    auto padded = xcdr1(sent->msg);
    padded.insert(padded.end(), 3, 0);
    EXPECT_TRUE(view_episode_cdr(Placed(padded, 0).bytes, view));
    padded.push_back(0);
    EXPECT_FALSE(view_episode_cdr(Placed(padded, 0).bytes, view)) << "4 bytes left over";
  }
  // The checks stay decode_episode's: a NaN read in place is refused as from a sample.
  m.states[3] = kNaN;
  activesense_msg_EpisodeResult view;
  const Placed nan(xcdr1(m.msg), 0);  // the view points into it
  ASSERT_TRUE(view_episode_cdr(nan.bytes, view));
  const auto refused = decode_episode(view);
  ASSERT_FALSE(refused);
  EXPECT_NE(refused.error().find("robot_entropy of state 0 is not finite"), std::string::npos)
      << refused.error();
}

// The reader against Cyclone's own serialiser (the type's ops, XCDR1, this machine's byte order,
// as a writer sends it): for episodes whose action counts leave every padding case before the
// rewards (0–7 bytes), and one with no transitions, Cyclone's bytes are the bytes Xcdr1 above
// writes, and they are read in place field for field (review of the in-place reader: Xcdr1 alone
// would check the reader against its own reading of XCDR1).
TEST(WireEpisodeCdr, CyclonesOwnSerialisationIsReadInPlace) {
  for (std::size_t transitions : {0, 1, 2, 3, 4, 5, 6, 7, 8, 41}) {
    Episode ep = valid_episode();
    ep.states.resize(transitions + 1, ep.states.front());
    ep.actions.assign(transitions, SensingAction::kLookAtBall);
    ep.rewards.assign(transitions, -1.25);
    if (transitions == 0) {
      ep.task = 2;  // an evaluation episode's facts alone
      ep.states.clear();
    }
    EpisodeMessage m;
    encode_episode(ep, m);
    dds_ostream_t os;
    dds_ostream_init(&os, 0, CDR_ENC_VERSION_1);
    dds_stream_write(&os, reinterpret_cast<const char*>(&m.msg),
                     activesense_msg_EpisodeResult_desc.m_ops);
    const std::vector<unsigned char> cyclone(os.m_buffer, os.m_buffer + os.m_index);
    dds_ostream_fini(&os);
    // Cyclone pads the whole to 4 bytes in the serdata; the stream itself stops at the last field.
    EXPECT_EQ(cyclone, xcdr1(m.msg)) << transitions << " transitions";
    const Placed p(cyclone, 0);
    activesense_msg_EpisodeResult view;
    ASSERT_TRUE(view_episode_cdr(p.bytes, view)) << transitions << " transitions";
    EXPECT_STREQ(view.experiment_id, m.msg.experiment_id);
    EXPECT_STREQ(view.worker_id, m.msg.worker_id);
    EXPECT_EQ(view.episode_index, m.msg.episode_index);
    EXPECT_EQ(view.policy_version, m.msg.policy_version);
    EXPECT_EQ(view.seed, m.msg.seed);
    EXPECT_EQ(view.outcome, m.msg.outcome);
    EXPECT_EQ(view.miss_distance_cm, m.msg.miss_distance_cm);
    EXPECT_EQ(view.total_return, m.msg.total_return);
    EXPECT_EQ(view.duration_s, m.msg.duration_s);
    EXPECT_EQ(view.state_width, m.msg.state_width);
    EXPECT_EQ(view.task, m.msg.task);
    ASSERT_EQ(view.states._length, m.msg.states._length);
    ASSERT_EQ(view.actions._length, m.msg.actions._length);
    ASSERT_EQ(view.rewards._length, m.msg.rewards._length);
    if (view.states._length > 0) {
      EXPECT_EQ(std::memcmp(view.states._buffer, m.msg.states._buffer,
                            view.states._length * sizeof(double)),
                0);
    }
    if (view.actions._length > 0) {
      EXPECT_EQ(std::memcmp(view.actions._buffer, m.msg.actions._buffer, view.actions._length), 0);
      EXPECT_EQ(std::memcmp(view.rewards._buffer, m.msg.rewards._buffer,
                            view.rewards._length * sizeof(double)),
                0);
    }
    const auto decoded = decode_episode(view);
    EXPECT_TRUE(decoded) << decoded.error();
  }
}

TEST(WireEpisodeCdr, BytesThatAreNoWholeMessageAreNotRead) {
  EpisodeMessage m;
  encode_episode(valid_episode(), m);
  const std::vector<unsigned char> good = xcdr1(m.msg);
  activesense_msg_EpisodeResult view;
  ASSERT_TRUE(view_episode_cdr(Placed(good, 0).bytes, view));
  // Every truncation (the data ends within a field, a length or a sequence).
  for (std::size_t n = 0; n < good.size(); ++n) {
    const std::vector<unsigned char> cut(good.begin(), good.begin() + n);
    EXPECT_FALSE(view_episode_cdr(Placed(cut, 0).bytes, view)) << "cut to " << n << " bytes";
  }
  // The same bytes 4 bytes off an 8-byte boundary: the doubles would be misaligned.
  EXPECT_FALSE(view_episode_cdr(Placed(good, 4).bytes, view));
  const auto spoiled = [&](std::size_t at, std::uint32_t value) {
    std::vector<unsigned char> b = good;
    std::memcpy(b.data() + at, &value, sizeof value);
    return view_episode_cdr(Placed(b, 0).bytes, view);
  };
  // experiment_id's length: 0 (no NUL), one byte short of its NUL, past the end, 2^32 - 1.
  EXPECT_FALSE(spoiled(0, 0));
  EXPECT_FALSE(spoiled(0, 5));
  EXPECT_FALSE(spoiled(0, static_cast<std::uint32_t>(good.size())));
  EXPECT_FALSE(spoiled(0, 0xffffffffu));
  // The states' length (after the 8 scalars: find it by the value it holds), huge or one more.
  const std::uint32_t states = m.msg.states._length;
  std::size_t at = 0;
  for (std::size_t i = 0; i + 4 <= good.size(); i += 4)
    if (std::memcmp(good.data() + i, &states, 4) == 0) {
      at = i;
      break;
    }
  ASSERT_NE(at, 0u);
  EXPECT_TRUE(spoiled(at, states));
  EXPECT_FALSE(spoiled(at, 0xffffffffu));
  EXPECT_FALSE(spoiled(at, 0x20000000u));  // 2^29 doubles: 4 GiB, past any buffer
  EXPECT_FALSE(spoiled(at, states + 1));
  // Nothing at all.
  EXPECT_FALSE(view_episode_cdr({}, view));
}

// ---- Policies

// Deterministic weights with no ties, and a basis off the defaults in every number it has.
LinearPolicyData odd_policy(bool opponent, bool held_block, bool entropy_squares) {
  LinearPolicyData d;
  d.basis.opponent = opponent;
  d.basis.held_block = held_block;
  d.basis.entropy_squares = entropy_squares;
  d.basis.tiling_one_edges_cm = {15, 27, 38, 52, 66};
  d.basis.tiling_two_edges_cm = {21, 33, 44, 58, 71};
  d.basis.tiling_weight = 0.4;
  d.basis.ball_bearing_scale *= 1.7;
  d.basis.robot_entropy_scale *= 0.6;
  d.basis.ball_entropy_scale *= 2.2;
  d.basis.goal_bearing_entropy_scale *= 0.9;
  d.basis.pan_distance_scale *= 1.3;
  d.basis.ball_speed_scale *= 3.0;
  d.basis.opponent_distance_scale *= 0.5;
  Rng rng(opponent * 4 + held_block * 2 + entropy_squares + 11);
  for (int i = 0; i < d.basis.size(); ++i) d.weights.push_back(rng.normal());
  return d;
}

std::vector<AugmentedState> probe_states() {
  std::vector<AugmentedState> out;
  Rng rng(2024);
  for (int i = 0; i < 400; ++i) {
    AugmentedState s;
    s.ball_distance_cm = 90.0 * rng.uniform();
    s.ball_bearing_rad = 3.0 * (rng.uniform() - 0.5);
    s.robot_entropy = 8.0 * rng.uniform();
    s.ball_entropy = 8.0 * rng.uniform();
    s.goal_bearing_entropy = 3.0 * rng.uniform();
    s.pan_rad = 3.0 * (rng.uniform() - 0.5);
    for (auto& p : s.target_pan_rad) p = 3.0 * (rng.uniform() - 0.5);
    s.ball_speed_cm_s = 200.0 * rng.uniform();
    s.opponent_distance_cm = 300.0 * rng.uniform();
    s.opponent_free_distance_cm = 300.0 * rng.uniform();
    s.ball_held = rng.uniform() < 0.3;
    out.push_back(s);
  }
  return out;
}

std::vector<SensingAction> actions_of(SensingPolicy& p, const std::vector<AugmentedState>& states) {
  Rng rng(1);
  std::vector<SensingAction> out;
  for (const auto& s : states) out.push_back(p.choose(s, rng));
  return out;
}

TEST(WirePolicy, EveryBasisOptionActsAsTheOriginalAndAsThePolicyFile) {
  const auto states = probe_states();
  for (bool opponent : {false, true})
    for (bool held : {false, true})
      for (bool squares : {false, true}) {
        const LinearPolicyData d = odd_policy(opponent, held, squares);
        SCOPED_TRACE(d.basis.id());
        const Policy p{id("exp"), 7, d};
        PolicyScratch scratch;
        const activesense_msg_Policy m = to_message(p, scratch);
        auto back = decode_policy(m);
        ASSERT_TRUE(back) << back.error();
        EXPECT_EQ(back->experiment, p.experiment);
        EXPECT_EQ(back->version, 7);
        ASSERT_TRUE(back->linear);
        const Basis& b = back->linear->basis;
        EXPECT_EQ(b.id(), d.basis.id());
        EXPECT_EQ(b.tiling_one_edges_cm, d.basis.tiling_one_edges_cm);
        EXPECT_EQ(b.tiling_two_edges_cm, d.basis.tiling_two_edges_cm);
        EXPECT_EQ(b.tiling_weight, d.basis.tiling_weight);
        EXPECT_EQ(b.ball_speed_scale, d.basis.ball_speed_scale);
        EXPECT_EQ(b.opponent_distance_scale, d.basis.opponent_distance_scale);
        EXPECT_EQ(back->linear->weights, d.weights);

        auto original = make_linear_policy(d);
        auto worker = make_sensing_policy(back.value());
        const auto expected = actions_of(*original, states);
        EXPECT_EQ(actions_of(*worker, states), expected);
        // A robot reads the policy file of the same policy.
        auto file = policy_from_json(policy_to_json({"exp", 7, d}));
        ASSERT_TRUE(file) << file.error();
        auto robot = make_linear_policy(file->policy);
        EXPECT_EQ(actions_of(*robot, states), expected);
        // The test can fail: rebuilt from the flags alone (as before), the basis acts otherwise.
        LinearPolicyData flags_only;
        flags_only.basis.opponent = opponent;
        flags_only.basis.held_block = held;
        flags_only.basis.entropy_squares = squares;
        flags_only.weights = d.weights;
        auto old = make_linear_policy(flags_only);
        EXPECT_NE(actions_of(*old, states), expected);
      }
}

TEST(WirePolicy, VersionZeroIsTheRandomPolicy) {
  const Policy p{id("exp"), 0, std::nullopt};
  PolicyScratch scratch;
  auto back = decode_policy(to_message(p, scratch));
  ASSERT_TRUE(back) << back.error();
  EXPECT_EQ(back->version, 0);
  EXPECT_FALSE(back->linear);
  EXPECT_EQ(make_sensing_policy(back.value())->name(), "random");
}

TEST(WirePolicy, BadPolicyMessagesAreRefusedNamingWhatIsWrong) {
  const LinearPolicyData d = odd_policy(true, true, true);
  static std::vector<double> short_edges = {10, 20, 30, 40};
  static std::vector<double> flat_edges = {10, 20, 20, 40, 50};
  static std::vector<double> nan_edges = {10, 20, kNaN, 40, 50};
  static std::vector<const char*> eight_actions(8, "ball");
  static std::vector<const char*> wrong_action = {"ball",    "marker0",  "marker1",
                                                  "marker2", "marker3",  "marker4",
                                                  "marker5", "own_goal", "target_goal"};
  struct Case {
    const char* what;
    std::function<void(activesense_msg_Policy&, std::vector<double>&)> spoil;
    const char* named;
  };
  const auto seq = [](std::vector<double>& v) {
    return dds::borrow_sequence<dds_sequence_double>(v);
  };
  const auto names = [](std::vector<const char*>& v) {
    dds_sequence_string s{};
    s._length = s._maximum = static_cast<std::uint32_t>(v.size());
    s._buffer = const_cast<char**>(v.data());
    return s;
  };
  const std::vector<Case> cases = {
      {"hostile id", [](auto& m, auto&) { m.experiment_id = dds::borrow_string("../../x"); },
       "experiment_id"},
      {"missing id", [](auto& m, auto&) { m.experiment_id = nullptr; }, "experiment_id is missing"},
      {"negative version", [](auto& m, auto&) { m.version = -1; }, "version must be >= 0"},
      {"random with weights", [](auto& m, auto&) { m.version = 0; },
       "version 0 is the random policy"},
      {"epsilon NaN", [](auto& m, auto&) { m.epsilon = kNaN; }, "epsilon"},
      {"epsilon above 1", [](auto& m, auto&) { m.epsilon = 1.5; }, "epsilon"},
      {"actions count", [&](auto& m, auto&) { m.actions = names(eight_actions); },
       "must name the 9 sensing actions"},
      {"actions order", [&](auto& m, auto&) { m.actions = names(wrong_action); },
       "action 7 must be target_goal"},
      {"actions missing", [](auto& m, auto&) { m.actions._buffer = nullptr; }, "action 0"},
      {"basis id vs flags", [](auto& m, auto&) { m.basis.opponent = false; },
       "does not match its flags"},
      {"basis id missing", [](auto& m, auto&) { m.basis.id = nullptr; }, "basis.id is missing"},
      {"intervals", [](auto& m, auto&) { m.basis.distance_intervals = 5; },
       "distance_intervals must be 6"},
      {"edges count", [&](auto& m, auto&) { m.basis.tiling_one_edges_cm = seq(short_edges); },
       "tiling_one_edges_cm must hold 5 edges"},
      {"edges increase", [&](auto& m, auto&) { m.basis.tiling_two_edges_cm = seq(flat_edges); },
       "tiling_two_edges_cm must increase"},
      {"edges finite", [&](auto& m, auto&) { m.basis.tiling_one_edges_cm = seq(nan_edges); },
       "tiling_one_edges_cm[2] must be finite"},
      {"tiling weight", [](auto& m, auto&) { m.basis.tiling_weight = kNaN; }, "tiling_weight"},
      {"scale zero", [](auto& m, auto&) { m.basis.ball_entropy_scale = 0.0; },
       "ball_entropy_scale"},
      {"scale inf", [](auto& m, auto&) { m.basis.pan_distance_scale = kInf; },
       "pan_distance_scale"},
      {"size", [](auto& m, auto&) { m.basis.size = 324; }, "basis.size 324 does not match"},
      {"weights count", [](auto& m, auto&) { m.weights._length -= 1; }, "weights hold 755"},
      {"weights NaN", [](auto&, auto& w) { w[100] = kNaN; }, "weights[100] is not finite"},
      {"weights inf", [](auto&, auto& w) { w[0] = -kInf; }, "weights[0] is not finite"},
  };
  for (const auto& c : cases) {
    Policy p{id("exp"), 3, d};
    PolicyScratch scratch;
    activesense_msg_Policy m = to_message(p, scratch);
    ASSERT_TRUE(decode_policy(m)) << "the base must pass (" << c.what << ")";
    c.spoil(m, p.linear->weights);
    auto back = decode_policy(m);
    ASSERT_FALSE(back) << c.what << ": accepted";
    EXPECT_NE(back.error().find(c.named), std::string::npos)
        << c.what << ": '" << back.error() << "' does not name '" << c.named << "'";
    EXPECT_EQ(back.error().rfind("Policy: ", 0), 0u) << back.error();
  }
}

// ---- The other messages

template <class Decode, class Msg>
void expect_refused(Decode decode, const Msg& m, const std::string& named, const char* what) {
  auto r = decode(m);
  ASSERT_FALSE(r) << what << ": accepted";
  EXPECT_EQ(r.kind(), ErrorKind::kInvalidArgument);
  EXPECT_NE(r.error().find(named), std::string::npos)
      << what << ": '" << r.error() << "' does not name '" << named << "'";
}

TEST(WireExperiment, RoundTripsAndRefusesMalformedForms) {
  const Experiment e{id("paper.1"), R"({"name": "paper"})", ""};
  auto back = decode_experiment(to_message(e));
  ASSERT_TRUE(back) << back.error();
  EXPECT_EQ(back->id, e.id);
  EXPECT_EQ(back->config_json, e.config_json);
  EXPECT_EQ(back->warm_start_json, "");
  static const std::string huge(kMaxConfigBytes + 1, ' ');
  for (const char* hostile : {"", "../../x", "/abs", "a/b", ".hidden", "x y"}) {
    auto m = to_message(e);
    m.experiment_id = dds::borrow_string(hostile);
    expect_refused(decode_experiment, m, "Experiment: experiment_id", hostile);
  }
  auto m = to_message(e);
  m.experiment_id = nullptr;
  expect_refused(decode_experiment, m, "experiment_id is missing", "null id");
  m = to_message(e);
  m.config_json = nullptr;
  expect_refused(decode_experiment, m, "config_json is missing", "null config");
  m.config_json = dds::borrow_string("");
  expect_refused(decode_experiment, m, "config_json is empty", "empty config");
  m.config_json = dds::borrow_string(huge);
  expect_refused(decode_experiment, m, "config_json is longer than 1048576", "huge config");
  m = to_message(e);
  m.warm_start_json = nullptr;
  expect_refused(decode_experiment, m, "warm_start_json is missing", "null warm start");
}

TEST(WireExperiment, CarriesItsClaimAndRefusesABadOne) {
  // The direct mode's defaults: any learner, attempt 1, RUNNING.
  const Experiment direct{id("paper.1"), "{}", ""};
  auto back = decode_experiment(to_message(direct));
  ASSERT_TRUE(back) << back.error();
  EXPECT_EQ(back->learner_id, "*");
  EXPECT_EQ(back->attempt, 1);
  EXPECT_EQ(back->state, ExperimentState::kRunning);
  for (const char* learner : {"", "*", "learner-2.lab"})
    for (auto state : {ExperimentState::kRunning, ExperimentState::kStopped}) {
      const Experiment e{id("exp"), "{}", "", learner, 7, state};
      auto b = decode_experiment(to_message(e));
      ASSERT_TRUE(b) << b.error();
      EXPECT_EQ(b->learner_id, learner);
      EXPECT_EQ(b->attempt, 7);
      EXPECT_EQ(b->state, state);
    }
  static const std::string long_learner(kMaxProcessIdLength + 1, 'l');
  struct Case {
    const char* what;
    std::function<void(activesense_msg_Experiment&)> spoil;
    const char* named;
  };
  const std::vector<Case> cases = {
      {"null learner", [](auto& m) { m.learner_id = nullptr; }, "learner_id is missing"},
      {"hostile learner", [](auto& m) { m.learner_id = dds::borrow_string("../l"); },
       "Experiment: learner_id must start with"},
      {"wildcard pattern", [](auto& m) { m.learner_id = dds::borrow_string("l*"); },
       "learner_id may hold only"},
      {"two wildcards", [](auto& m) { m.learner_id = dds::borrow_string("**"); }, "learner_id"},
      {"long learner", [](auto& m) { m.learner_id = dds::borrow_string(long_learner); },
       "learner_id is longer than 128"},
      {"attempt 0", [](auto& m) { m.attempt = 0; }, "attempt must be >= 1, got 0"},
      {"negative attempt", [](auto& m) { m.attempt = -5; }, "attempt must be >= 1, got -5"},
      {"null state", [](auto& m) { m.state = nullptr; }, "state is missing"},
      {"empty state", [](auto& m) { m.state = dds::borrow_string(""); },
       "state '' is not RUNNING or STOPPED"},
      {"lower case", [](auto& m) { m.state = dds::borrow_string("running"); },
       "state 'running' is not RUNNING or STOPPED"},
      {"a learner's state", [](auto& m) { m.state = dds::borrow_string("SUCCEEDED"); },
       "state 'SUCCEEDED' is not RUNNING or STOPPED"},
      {"pending", [](auto& m) { m.state = dds::borrow_string("PENDING"); }, "'PENDING'"},
  };
  for (const auto& c : cases) {
    auto m = to_message(direct);
    c.spoil(m);
    expect_refused(decode_experiment, m, c.named, c.what);
  }
}

TEST(WireWorkOrder, RoundTripsAndRefusesMalformedForms) {
  const WorkOrder o{id("exp"), "host-12", 99, 2, "{}", {4, 5, 6}};
  auto back = decode_work_order(to_message(o));
  ASSERT_TRUE(back) << back.error();
  EXPECT_EQ(back->experiment, o.experiment);
  EXPECT_EQ(back->worker_id, "host-12");
  EXPECT_EQ(back->order_id, 99u);
  EXPECT_EQ(back->policy_version, 2);
  EXPECT_EQ(back->episode_indices, o.episode_indices);
  EXPECT_EQ(back->task_json, "");  // training
  WorkOrder task = o;
  task.task_json = R"({"task": 2, "strategy": "greedy", "seed": 2001})";
  auto task_back = decode_work_order(to_message(task));
  ASSERT_TRUE(task_back) << task_back.error();
  EXPECT_EQ(task_back->task_json, task.task_json);
  static const std::string huge_task(kMaxTaskBytes + 1, ' ');
  static std::vector<std::uint64_t> none, too_many(kMaxOrderEpisodes + 1, 1),
      beyond = {1, kMaxEpisodeIndex + 1};
  struct Case {
    const char* what;
    std::function<void(activesense_msg_WorkOrder&)> spoil;
    const char* named;
  };
  const std::vector<Case> cases = {
      {"hostile id", [](auto& m) { m.experiment_id = dds::borrow_string("../x"); },
       "experiment_id"},
      {"bad worker", [](auto& m) { m.worker_id = dds::borrow_string("w/../x"); }, "worker_id"},
      {"no worker", [](auto& m) { m.worker_id = nullptr; }, "worker_id is missing"},
      {"order 0", [](auto& m) { m.order_id = 0; }, "order_id must be > 0"},
      {"version -1", [](auto& m) { m.policy_version = -1; }, "policy_version must be >= 0"},
      {"no config", [](auto& m) { m.config_json = nullptr; }, "config_json is missing"},
      {"empty config", [](auto& m) { m.config_json = dds::borrow_string(""); },
       "config_json is empty"},
      {"no episodes",
       [](auto& m) {
         m.episode_indices = dds::borrow_sequence<dds_sequence_unsigned_long_long>(none);
       },
       "episode_indices is empty"},
      {"too many",
       [](auto& m) {
         m.episode_indices = dds::borrow_sequence<dds_sequence_unsigned_long_long>(too_many);
       },
       "at most 10000"},
      {"index range",
       [](auto& m) {
         m.episode_indices = dds::borrow_sequence<dds_sequence_unsigned_long_long>(beyond);
       },
       "episode_indices[1]"},
      {"no task", [](auto& m) { m.task_json = nullptr; }, "task_json is missing"},
      {"huge task", [](auto& m) { m.task_json = dds::borrow_string(huge_task); },
       "task_json is longer than 1048576"},
  };
  for (const auto& c : cases) {
    auto m = to_message(o);
    c.spoil(m);
    expect_refused(decode_work_order, m, c.named, c.what);
  }
}

TEST(WireStatus, RoundTripsEveryStateAndRefusesOldOrUnknownNames) {
  for (auto s : {ExperimentState::kPending, ExperimentState::kRunning, ExperimentState::kSucceeded,
                 ExperimentState::kFailed, ExperimentState::kStopped}) {
    ExperimentStatus st{id("exp"), s, 2, 5, 2, 120, 3, "why"};
    st.unordered_samples = 17;
    auto back = decode_status(to_message(st));
    ASSERT_TRUE(back) << back.error();
    EXPECT_EQ(back->state, s);
    EXPECT_EQ(back->batches_done, 2);
    EXPECT_EQ(back->batches_total, 5);
    EXPECT_EQ(back->episodes_stored, 120u);
    EXPECT_EQ(back->rejected_samples, 3u);
    EXPECT_EQ(back->unordered_samples, 17u);
    EXPECT_EQ(back->error, "why");
  }
  const ExperimentStatus st{id("exp"), ExperimentState::kRunning, 1, 3, 1, 0, 0, ""};
  for (const char* name : {"running", "done", "queued", "", "RUNNING "}) {
    auto m = to_message(st);
    m.state = dds::borrow_string(name);
    expect_refused(decode_status, m, "is not one of PENDING, RUNNING", name);
  }
  auto m = to_message(st);
  m.state = nullptr;
  expect_refused(decode_status, m, "state is missing", "null state");
  m = to_message(st);
  m.batches_done = 4;
  expect_refused(decode_status, m, "0 <= done <= total", "done beyond total");
  m.batches_done = -1;
  expect_refused(decode_status, m, "0 <= done <= total", "negative done");
  m = to_message(st);
  m.policy_version = -3;
  expect_refused(decode_status, m, "policy_version", "negative version");
  m = to_message(st);
  m.experiment_id = dds::borrow_string("");
  expect_refused(decode_status, m, "experiment_id must not be empty", "empty id");
  m = to_message(st);
  m.error = nullptr;
  expect_refused(decode_status, m, "error is missing", "null error");
}

TEST(WireStatus, CarriesTheLearnerAttemptAndPhase) {
  for (auto phase : {Phase::kTraining, Phase::kTuning, Phase::kEvaluation, Phase::kDone}) {
    const ExperimentStatus st{
        id("exp"), ExperimentState::kRunning, 3, 3, 3, 12, 0, "", "learner-b", 2, phase, 40, 300};
    auto back = decode_status(to_message(st));
    ASSERT_TRUE(back) << back.error();
    EXPECT_EQ(back->learner_id, "learner-b");
    EXPECT_EQ(back->attempt, 2);
    EXPECT_EQ(back->phase, phase);
    EXPECT_EQ(back->phase_episodes_done, 40u);
    EXPECT_EQ(back->phase_episodes_total, 300u);
  }
  const ExperimentStatus st{id("exp"), ExperimentState::kRunning, 1, 3, 1, 0, 0, "", "l", 1};
  struct Case {
    const char* what;
    std::function<void(activesense_msg_ExperimentStatus&)> spoil;
    const char* named;
  };
  const std::vector<Case> cases = {
      {"null learner", [](auto& m) { m.learner_id = nullptr; }, "learner_id is missing"},
      {"hostile learner", [](auto& m) { m.learner_id = dds::borrow_string("../l"); },
       "learner_id must start with"},
      {"any learner", [](auto& m) { m.learner_id = dds::borrow_string("*"); },
       "learner_id must start with a letter or a digit, got '*'"},
      {"learner without attempt", [](auto& m) { m.attempt = 0; }, "attempt must be >= 1, got 0"},
      {"attempt without learner",
       [](auto& m) {
         m.learner_id = dds::borrow_string("");
         m.attempt = 3;
       },
       "attempt 3 names no learner"},
      {"null phase", [](auto& m) { m.phase = nullptr; }, "phase is missing"},
      {"unknown phase", [](auto& m) { m.phase = dds::borrow_string("Training"); },
       "phase 'Training' is not one of training, tuning, evaluation, done"},
      {"done beyond total",
       [](auto& m) {
         m.phase_episodes_done = 5;
         m.phase_episodes_total = 4;
       },
       "phase_episodes_done 5 is beyond phase_episodes_total 4"},
      // The API keeps the counts as int64 (review of #17: 2^64 - 1 was stored as -1).
      {"unordered beyond int64", [](auto& m) { m.unordered_samples = ~0ULL; },
       "unordered_samples 18446744073709551615 is beyond 2^63 - 1"},
      {"rejected beyond int64", [](auto& m) { m.rejected_samples = 1ULL << 63; },
       "rejected_samples 9223372036854775808 is beyond 2^63 - 1"},
      {"stored beyond int64", [](auto& m) { m.episodes_stored = ~0ULL; },
       "episodes_stored 18446744073709551615 is beyond 2^63 - 1"},
      {"total beyond int64",
       [](auto& m) {
         m.phase_episodes_total = ~0ULL;
         m.phase_episodes_done = 1;
       },
       "phase_episodes_total 18446744073709551615 is beyond 2^63 - 1"},
  };
  for (const auto& c : cases) {
    auto m = to_message(st);
    c.spoil(m);
    expect_refused(decode_status, m, c.named, c.what);
  }
  // The largest count the API can keep passes.
  auto m = to_message(st);
  m.unordered_samples = m.rejected_samples = m.episodes_stored = (1ULL << 63) - 1;
  auto back = decode_status(m);
  ASSERT_TRUE(back) << back.error();
  EXPECT_EQ(back->unordered_samples, (1ULL << 63) - 1);
}

TEST(WireStatus, ARefusalAnswersUnderTheIdAsSentAndIsNoValidStatus) {
  const Refusal r{"../../x", "invalid argument: experiment_id must start with a letter"};
  const auto m = to_message(r);
  ASSERT_TRUE(m);
  EXPECT_STREQ(m->experiment_id, "../../x");
  EXPECT_STREQ(m->state, "FAILED");
  EXPECT_STREQ(m->error, r.error.c_str());
  expect_refused(decode_status, *m, "experiment_id must start with", "a refusal");
  const Refusal longest{std::string(kMaxRefusedIdBytes, 'x'), "e"},
      too_long{std::string(kMaxRefusedIdBytes + 1, 'x'), "e"};
  EXPECT_TRUE(to_message(longest));
  EXPECT_FALSE(to_message(too_long));
  activesense_msg_Experiment e{};
  EXPECT_EQ(id_as_sent(e), "");
  const std::string huge(10'000, 'y');
  e.experiment_id = dds::borrow_string(huge);
  EXPECT_EQ(id_as_sent(e).size(), kMaxRefusedIdBytes + 1);  // too long to answer, and bounded
}

// The policy file an experiment's batch learns (version batch + 1).
std::string policy_json_of(const char* experiment, std::int64_t version) {
  return policy_to_json({experiment, version, odd_policy(true, false, true)}).dump();
}

TEST(WireBatchReport, RoundTripsAndRefusesMalformedForms) {
  const BatchReport r{id("exp"), 4, R"({"batch": 4})", "learner-1", 2, policy_json_of("exp", 5)};
  auto back = decode_batch_report(to_message(r));
  ASSERT_TRUE(back) << back.error();
  EXPECT_EQ(back->batch, 4);
  EXPECT_EQ(back->report_json, r.report_json);
  EXPECT_EQ(back->learner_id, "learner-1");
  EXPECT_EQ(back->attempt, 2);
  EXPECT_EQ(back->policy_json, r.policy_json);
  EXPECT_EQ(back->warm_start_json, "");
  BatchReport last = r;
  last.warm_start_json = R"({"A": [], "b": [], "weights": []})";
  auto last_back = decode_batch_report(to_message(last));
  ASSERT_TRUE(last_back) << last_back.error();
  EXPECT_EQ(last_back->warm_start_json, last.warm_start_json);
  static const std::string other_experiment = policy_json_of("other", 5),
                           other_version = policy_json_of("exp", 4),
                           huge_policy(kMaxPolicyBytes + 1, ' '),
                           huge_warm(kMaxWarmStartBytes + 1, ' ');
  static std::string nan_weight = [] {
    auto j = policy_to_json({"exp", 5, odd_policy(true, false, true)});
    j["weights"][3] = "NaN";
    return j.dump();
  }();
  struct Case {
    const char* what;
    std::function<void(activesense_msg_BatchReport&)> spoil;
    const char* named;
  };
  const std::vector<Case> cases = {
      {"null learner", [](auto& m) { m.learner_id = nullptr; }, "learner_id is missing"},
      {"empty learner", [](auto& m) { m.learner_id = dds::borrow_string(""); }, "learner_id"},
      {"hostile learner", [](auto& m) { m.learner_id = dds::borrow_string("../l"); },
       "learner_id must start with"},
      {"attempt 0", [](auto& m) { m.attempt = 0; }, "attempt must be >= 1"},
      {"null policy", [](auto& m) { m.policy_json = nullptr; }, "policy_json is missing"},
      {"empty policy", [](auto& m) { m.policy_json = dds::borrow_string(""); },
       "policy_json is not JSON"},
      {"policy not JSON", [](auto& m) { m.policy_json = dds::borrow_string("{\"w\": [1,"); },
       "policy_json is not JSON"},
      {"policy not a policy", [](auto& m) { m.policy_json = dds::borrow_string("[1, 2]"); },
       "policy_json: "},
      {"policy NaN weight", [](auto& m) { m.policy_json = dds::borrow_string(nan_weight); },
       "policy_json: "},
      {"another experiment's policy",
       [](auto& m) { m.policy_json = dds::borrow_string(other_experiment); },
       "policy_json is experiment 'other''s"},
      {"policy of another batch",
       [](auto& m) { m.policy_json = dds::borrow_string(other_version); },
       "policy_json has policy version 4, batch 4 learns version 5"},
      {"huge policy", [](auto& m) { m.policy_json = dds::borrow_string(huge_policy); },
       "policy_json is longer than 1048576"},
      {"null warm start", [](auto& m) { m.warm_start_json = nullptr; },
       "warm_start_json is missing"},
      {"huge warm start", [](auto& m) { m.warm_start_json = dds::borrow_string(huge_warm); },
       "warm_start_json is longer than 67108864"},
  };
  for (const auto& c : cases) {
    auto m = to_message(r);
    c.spoil(m);
    expect_refused(decode_batch_report, m, c.named, c.what);
  }
  auto m = to_message(r);
  m.batch = -1;
  expect_refused(decode_batch_report, m, "batch must be >= 0", "negative batch");
  m = to_message(r);
  m.report_json = nullptr;
  expect_refused(decode_batch_report, m, "report_json is missing", "null report");
  m = to_message(r);
  m.experiment_id = dds::borrow_string("a\\b");
  expect_refused(decode_batch_report, m, "experiment_id", "backslash id");
}

TEST(WireEvaluation, RoundTripsAndRefusesMalformedForms) {
  const Evaluation e{id("exp"), "learner-1", 3,
                     R"({"tuning": [], "evaluation": [], "paired": []})"};
  auto back = decode_evaluation(to_message(e));
  ASSERT_TRUE(back) << back.error();
  EXPECT_EQ(back->experiment, e.experiment);
  EXPECT_EQ(back->learner_id, "learner-1");
  EXPECT_EQ(back->attempt, 3);
  EXPECT_EQ(back->results_json, e.results_json);
  static const std::string huge = "{\"x\": \"" + std::string(kMaxResultsBytes, 'x') + "\"}";
  static const std::string deep = std::string(100'000, '[') + std::string(100'000, ']');
  struct Case {
    const char* what;
    std::function<void(activesense_msg_Evaluation&)> spoil;
    const char* named;
  };
  const std::vector<Case> cases = {
      {"hostile id", [](auto& m) { m.experiment_id = dds::borrow_string("../x"); },
       "Evaluation: experiment_id"},
      {"null learner", [](auto& m) { m.learner_id = nullptr; }, "learner_id is missing"},
      {"any learner", [](auto& m) { m.learner_id = dds::borrow_string("*"); }, "learner_id"},
      {"attempt 0", [](auto& m) { m.attempt = 0; }, "attempt must be >= 1"},
      {"null results", [](auto& m) { m.results_json = nullptr; }, "results_json is missing"},
      {"empty results", [](auto& m) { m.results_json = dds::borrow_string(""); },
       "results_json is not a JSON object"},
      {"not JSON", [](auto& m) { m.results_json = dds::borrow_string("{\"tuning\": "); },
       "results_json is not a JSON object"},
      {"an array", [](auto& m) { m.results_json = dds::borrow_string("[]"); },
       "results_json is not a JSON object"},
      {"deeply nested", [](auto& m) { m.results_json = dds::borrow_string(deep); },
       "results_json is not a JSON object"},
      {"huge", [](auto& m) { m.results_json = dds::borrow_string(huge); },
       "results_json is longer than 1048576"},
  };
  for (const auto& c : cases) {
    auto m = to_message(e);
    c.spoil(m);
    expect_refused(decode_evaluation, m, c.named, c.what);
  }
}

TEST(WireAck, RoundTripsAndRefusesMalformedForms) {
  for (bool evaluated : {false, true}) {
    const Ack a{id("exp"), 3, evaluated};
    auto back = decode_ack(to_message(a));
    ASSERT_TRUE(back) << back.error();
    EXPECT_EQ(back->experiment, a.experiment);
    EXPECT_EQ(back->batches_stored, 3);
    EXPECT_EQ(back->evaluation_stored, evaluated);
  }
  const Ack a{id("exp"), 0, false};
  auto m = to_message(a);
  m.batches_stored = -1;
  expect_refused(decode_ack, m, "Ack: batches_stored must be >= 0, got -1", "negative batches");
  m = to_message(a);
  m.experiment_id = dds::borrow_string("../../x");
  expect_refused(decode_ack, m, "Ack: experiment_id", "hostile id");
  m.experiment_id = nullptr;
  expect_refused(decode_ack, m, "experiment_id is missing", "null id");
}

TEST(WireHeartbeat, RoundTripsAndRefusesMalformedForms) {
  for (Role role : {Role::kWorker, Role::kLearner}) {
    const Heartbeat h{"node-3.lab-42", role, 17, 5};
    auto back = decode_heartbeat(to_message(h));
    ASSERT_TRUE(back) << back.error();
    EXPECT_EQ(back->process_id, h.process_id);
    EXPECT_EQ(back->role, role);
    EXPECT_EQ(back->sequence_number, 17u);
    EXPECT_EQ(back->episodes_done, 5u);
  }
  const Heartbeat h{"w", Role::kWorker, 1, 0};
  auto m = to_message(h);
  m.role = dds::borrow_string("robot");
  expect_refused(decode_heartbeat, m, "role 'robot'", "unknown role");
  m.role = nullptr;
  expect_refused(decode_heartbeat, m, "role is missing", "null role");
  m = to_message(h);
  m.process_id = dds::borrow_string("*");
  expect_refused(decode_heartbeat, m, "process_id", "wildcard id");
  m.process_id = nullptr;
  expect_refused(decode_heartbeat, m, "process_id is missing", "null id");
}

TEST(WireIds, ProcessIdsFollowTheExperimentIdRuleUpTo128) {
  EXPECT_TRUE(check_process_id("host-1234.example.org_7"));
  EXPECT_TRUE(check_process_id(std::string(128, 'h')));
  for (const char* bad : {"", "-x", "a b", "a/b", "w*", "x\n"})
    EXPECT_FALSE(check_process_id(bad, "--id")) << bad;
  EXPECT_FALSE(check_process_id(std::string(129, 'h')));
  auto s = check_process_id("../w", "--id");
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().rfind("--id ", 0), 0u) << s.error();
  EXPECT_TRUE(ExperimentId::check("paper"));
  EXPECT_FALSE(ExperimentId::check(std::string(65, 'a')));
}

}  // namespace
}  // namespace activesense::wire
