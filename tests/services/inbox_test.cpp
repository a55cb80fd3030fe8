// The learner's inbox against Cyclone DDS on loopback (DDS domains 58, 66-69, used by no other
// test): each sample is read in place from the serialised form Cyclone keeps it in, and what
// cannot be read so (another encoding) is deserialised by Cyclone into a pooled sample. The
// samples are a pool reused for every episode, so episodes of any length in any order (long
// after short, short after long: Cyclone regrows a reused sample's arrays, and must never cut them
// short) must each come out whole, checked, and named by their sender, through the main thread's
// path (collect taking from the reader) as through the receive thread's (the listener's take,
// which wakes the main thread).
#include "inbox.hpp"

#include <gtest/gtest.h>
#include <malloc.h>

#include <cstring>
#include <vector>

#include "episode/episode_wire.hpp"
#include "support/eventually.hpp"
#include "wire/topics.hpp"

namespace activesense::learner {
namespace {

constexpr testing_support::Eventually eventually{30, std::chrono::milliseconds(5)};
// One DDS domain per test: ctest runs them side by side, and a test's reader would take another's
// episodes.
constexpr int kDomainReused = 66, kDomainListener = 67, kDomainLong = 68, kDomainLongId = 69;
constexpr int kDomainXcdr2 = 58;

// Transitions of episode i: long after short and short after long, up to six times the longest
// default episode.
std::size_t transitions_of(std::uint64_t i) {
  constexpr std::size_t kLengths[] = {1, 250, 3, 100, 101, 40};
  return kLengths[i % std::size(kLengths)];
}

EpisodeResult episode(std::uint64_t i) {
  EpisodeResult r;
  const std::size_t t = transitions_of(i);
  r.states.resize(t + 1);
  for (std::size_t k = 0; k <= t; ++k)
    r.states[k].ball_distance_cm = static_cast<double>(i * 1000 + k);
  r.actions.assign(t, SensingAction::kLookAtBall);
  r.rewards.assign(t, -1.0 - static_cast<double>(i));
  return r;
}

// An arrival read in place from Cyclone's serialised sample (wire::view_episode_cdr): its
// message's strings and arrays point into the sample's bytes, and nothing was deserialised.
void expect_in_place(const Inbox::Arrival& a) {
  const auto bytes = a.cdr.bytes();
  ASSERT_FALSE(bytes.empty());
  const auto inside = [&](const void* p) {
    const auto* c = static_cast<const unsigned char*>(p);
    return c >= bytes.data() && c < bytes.data() + bytes.size();
  };
  EXPECT_TRUE(inside(a.message.experiment_id));
  EXPECT_TRUE(inside(a.message.worker_id));
  if (a.message.actions._length > 0) {
    EXPECT_TRUE(inside(a.message.states._buffer));
    EXPECT_TRUE(inside(a.message.actions._buffer));
    EXPECT_TRUE(inside(a.message.rewards._buffer));
  }
  EXPECT_EQ(a.sample.value.states._buffer, nullptr) << "deserialised";
}

// Every arrival holds the episode of its index, whole: its lengths and every state value sent.
void expect_whole(const Inbox::Arrival& a, std::vector<int>& seen) {
  ASSERT_TRUE(a.decoded.has_value());
  expect_in_place(a);
  ASSERT_TRUE(*a.decoded) << a.decoded->error();
  const wire::EpisodeView& v = a.decoded->value();
  const std::uint64_t i = v.facts.episode_index;
  ASSERT_LT(i, seen.size());
  ++seen[i];
  EXPECT_EQ(a.sender, "w1");
  wire::EpisodeMessage sent;
  encode_episode({"inbox", i, "w1", 0}, episode(i), sent);
  ASSERT_EQ(v.actions.size(), transitions_of(i)) << "episode " << i;
  ASSERT_EQ(v.states.size(), sent.states.size()) << "episode " << i;
  EXPECT_EQ(std::memcmp(v.states.data(), sent.states.data(), sent.states.size() * sizeof(double)),
            0)
      << "episode " << i;
  ASSERT_EQ(v.rewards.size(), sent.rewards.size());
  EXPECT_EQ(v.rewards.back(), sent.rewards.back());
}

// The same for an arrival Cyclone deserialised into its pooled sample (not read in place): its
// episode of its index, whole.
void expect_whole_from_the_pool(const Inbox::Arrival& a, std::vector<int>& seen) {
  ASSERT_TRUE(a.decoded.has_value());
  ASSERT_TRUE(*a.decoded) << a.decoded->error();
  const wire::EpisodeView& v = a.decoded->value();
  ASSERT_LT(v.facts.episode_index, seen.size());
  ++seen[v.facts.episode_index];
  EXPECT_EQ(v.states.data(), a.sample.value.states._buffer) << "not Cyclone's deserialisation";
  EXPECT_EQ(v.actions.size(), transitions_of(v.facts.episode_index));
  EXPECT_EQ(v.states[v.states.size() - wire::kStateWidth],
            static_cast<double>(v.facts.episode_index * 1000 + v.actions.size()));
}

struct Pair {
  std::unique_ptr<dds::Participant> in, out;
  explicit Pair(int domain) {
    dds::DomainOptions o;
    o.domain_id = domain;
    auto a = dds::Participant::create(o), b = dds::Participant::create(o);
    EXPECT_TRUE(a && b);
    if (a && b) in = std::move(a.value()), out = std::move(b.value());
  }
};

// The main thread's reader of the inbox (no listener).
auto open_inbox_reader(Pair& p, Inbox& inbox) {
  return dds::open_reader<activesense_msg_EpisodeResult>(*p.in, {}, wire::kWorkerPartitions,
                                                         &inbox.senders());
}

// Worker w1's episode writer, once it is matched by `readers` readers (expects the match).
auto open_matched_writer(Pair& p, std::size_t readers) {
  auto w = dds::open_writer<activesense_msg_EpisodeResult>(*p.out, wire::worker_partition("w1"));
  EXPECT_TRUE(w) << w.error();
  if (w) {
    EXPECT_TRUE(eventually([&] { return w->matched_readers() == static_cast<int>(readers); }));
  }
  return w;
}

// Worker w1's episode writer in XCDR2 (data representation QoS), matched by the one reader: the
// in-place reader reads only XCDR1, so Cyclone deserialises such samples into pooled ones (the
// fallback path, where pooled samples grow).
class Xcdr2Writer {
 public:
  explicit Xcdr2Writer(Pair& p) {
    dds_qos_t* q = dds_create_qos();
    dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_SECS(10));
    dds_qset_history(q, DDS_HISTORY_KEEP_ALL, 0);
    const std::string partition = wire::worker_partition("w1");
    dds_qset_partition1(q, partition.c_str());
    const dds_data_representation_id_t xcdr2[] = {DDS_DATA_REPRESENTATION_XCDR2};
    dds_qset_data_representation(q, 1, xcdr2);
    topic_ = dds_create_topic(p.out->get(), &activesense_msg_EpisodeResult_desc,
                              dds::Topic<activesense_msg_EpisodeResult>::name, nullptr, nullptr);
    publisher_ = dds_create_publisher(p.out->get(), q, nullptr);
    writer_ = dds_create_writer(publisher_, topic_, q, nullptr);
    dds_delete_qos(q);
  }
  ~Xcdr2Writer() {
    if (writer_ > 0) dds_delete(writer_);
    if (publisher_ > 0) dds_delete(publisher_);
    if (topic_ > 0) dds_delete(topic_);
  }
  Xcdr2Writer(const Xcdr2Writer&) = delete;
  Xcdr2Writer& operator=(const Xcdr2Writer&) = delete;
  // Created and matched by the learner's reader.
  bool ready() const {
    return writer_ > 0 && eventually([&] {
             dds_publication_matched_status_t s{};
             return dds_get_publication_matched_status(writer_, &s) == 0 && s.current_count == 1;
           });
  }
  bool write(const activesense_msg_EpisodeResult& m) { return dds_write(writer_, &m) == 0; }
  bool wait_for_acks(double seconds) {
    return dds_wait_for_acks(writer_, static_cast<dds_duration_t>(seconds * 1e9)) == 0;
  }

 private:
  dds_entity_t topic_ = 0, publisher_ = 0, writer_ = 0;
};

// Episodes 0..n-1 (episode(i)), written and acknowledged.
template <class Writer>
void write_ordinary(Writer& w, std::uint64_t n) {
  wire::EpisodeMessage m;
  for (std::uint64_t i = 0; i < n; ++i) {
    encode_episode({"inbox", i, "w1", 0}, episode(i), m);
    ASSERT_TRUE(w.write(m.msg));
  }
  ASSERT_TRUE(w.wait_for_acks(20.0));
}

void write_episodes(Pair& p, std::uint64_t n, std::size_t readers) {
  auto w = open_matched_writer(p, readers);
  ASSERT_TRUE(w);
  write_ordinary(*w, n);
}

// Collects through the main thread's path until `n` episodes came out, each given to `check`,
// recycling after every look; true when they all came.
template <class Check>
bool collect_all(Inbox& inbox, dds_entity_t reader, bool timed_out, std::uint64_t n,
                 Check&& check) {
  std::uint64_t got = 0;
  const bool all = eventually([&] {
    for (const auto& a : inbox.collect(reader, timed_out)) {
      check(*a);
      ++got;
    }
    inbox.recycle();
    return got >= n;
  });
  EXPECT_EQ(got, n);
  return all;
}

// Episodes 0..n-1 come out through the main thread's path, each once, whole and read in place.
void expect_each_once_in_place(Inbox& inbox, dds_entity_t reader, bool timed_out, std::uint64_t n) {
  std::vector<int> seen(n, 0);
  ASSERT_TRUE(collect_all(inbox, reader, timed_out, n,
                          [&](const Inbox::Arrival& a) { expect_whole(a, seen); }));
  for (std::uint64_t i = 0; i < n; ++i) EXPECT_EQ(seen[i], 1) << "episode " << i;
  EXPECT_EQ(inbox.deserialised(), 0u);
}

TEST(Inbox, EpisodesOfEveryLengthComeOutWholeThroughReusedSamples) {
  Pair p(kDomainReused);
  ASSERT_TRUE(p.in && p.out);
  Inbox inbox;
  auto reader = open_inbox_reader(p, inbox);
  ASSERT_TRUE(reader) << reader.error();
  // More than the pool holds, so samples are reused many times over with other lengths.
  constexpr std::uint64_t kEpisodes = Inbox::kEpisodes * 2 + 7;
  write_episodes(p, kEpisodes, 1);
  // The main thread's path: nothing woke it, so after a quiet look it takes from the reader.
  expect_each_once_in_place(inbox, reader->get(), true, kEpisodes);
}

TEST(Inbox, TheListenersTakeHandsOnEveryEpisodeWholeAndWakesTheMainThread) {
  Pair p(kDomainListener);
  ASSERT_TRUE(p.in && p.out);
  Inbox inbox;
  auto wake = dds::GuardCondition::create(*p.in);
  ASSERT_TRUE(wake) << wake.error();
  inbox.set_wake(&wake.value());
  auto ws = dds::WaitSet::create(*p.in);
  ASSERT_TRUE(ws && ws->attach(wake.value()));
  auto reader = dds::open_reader<activesense_msg_EpisodeResult>(
      *p.in, [&](dds_entity_t r) { inbox.take(r); }, wire::kWorkerPartitions, &inbox.senders());
  ASSERT_TRUE(reader) << reader.error();
  constexpr std::uint64_t kEpisodes = 600;
  write_episodes(p, kEpisodes, 1);
  // The first arrival after a quiet spell raised the wake-up.
  EXPECT_TRUE(ws->wait(10.0));
  expect_each_once_in_place(inbox, reader->get(), false, kEpisodes);
}

// A sender of very long episodes cannot leave the pool's samples holding their arrays: a recycled
// sample whose arrays outgrew Inbox::kKeptArrayBytes gives them back, and is then reused for an
// ordinary episode, whole. (Without the bound the spares held 25 MB: the three long episodes'
// arrays, 8.5 MB each.)
TEST(Inbox, ASampleGrownByAVeryLongEpisodeGivesItsArraysBackWhenRecycled) {
  Pair p(kDomainLong);
  ASSERT_TRUE(p.in && p.out);
  Inbox inbox;
  auto reader = open_inbox_reader(p, inbox);
  ASSERT_TRUE(reader) << reader.error();
  // In XCDR2: read in place, nothing would grow a pooled sample (see Xcdr2Writer).
  Xcdr2Writer w(p);
  ASSERT_TRUE(w.ready()) << "the XCDR2 writer never matched the learner's reader";
  constexpr std::size_t kLong = 50'000;  // 8.5 MB of arrays; the wire allows 2^20 transitions
  wire::EpisodeMessage m;
  EpisodeResult long_episode = episode(0);
  long_episode.states.resize(kLong + 1);
  long_episode.actions.assign(kLong, SensingAction::kLookAtBall);
  long_episode.rewards.assign(kLong, -1.0);
  for (std::uint64_t i = 0; i < 3; ++i) {
    encode_episode({"inbox", i, "w1", 0}, long_episode, m);
    ASSERT_TRUE(w.write(m.msg));
  }
  ASSERT_TRUE(w.wait_for_acks(20.0));
  ASSERT_TRUE(collect_all(inbox, reader->get(), true, 3, [&](const Inbox::Arrival& a) {
    ASSERT_TRUE(a.decoded.has_value() && *a.decoded);
    EXPECT_EQ(a.decoded->value().actions.size(), kLong);
    EXPECT_EQ(a.decoded->value().states.data(), a.sample.value.states._buffer)
        << "not deserialised into the pooled sample";
  }));
  EXPECT_EQ(inbox.deserialised(), 3u);
  EXPECT_LE(inbox.spare_array_bytes(), Inbox::kKeptArrayBytes)
      << "the spares still hold the long episodes' arrays";
  // The pool goes on: ordinary episodes after the long ones, into the same samples, come out whole.
  write_ordinary(w, 12);
  std::vector<int> seen(12, 0);
  ASSERT_TRUE(collect_all(inbox, reader->get(), true, 12,
                          [&](const Inbox::Arrival& a) { expect_whole_from_the_pool(a, seen); }));
  for (int n : seen) EXPECT_EQ(n, 1);
}

// The same through the strings (review of 522fbc4): Cyclone reuses a sample's strings as it does
// its arrays, growing them for a longer one; decode_episode refuses an id over 64 bytes only after
// it was received. Three episodes with an 8 MB experiment_id, then ordinary ones into the same
// samples. (Without the strings' bound their ids' buffers were 8 MB each.)
TEST(Inbox, ASampleGrownByAVeryLongIdGivesItBackWhenRecycled) {
  Pair p(kDomainLongId);
  ASSERT_TRUE(p.in && p.out);
  Inbox inbox;
  auto reader = open_inbox_reader(p, inbox);
  ASSERT_TRUE(reader) << reader.error();
  Xcdr2Writer w(p);  // into pooled samples, as the test above
  ASSERT_TRUE(w.ready()) << "the XCDR2 writer never matched the learner's reader";
  std::string long_id(8u << 20, 'x');
  wire::EpisodeMessage m;
  for (std::uint64_t i = 0; i < 3; ++i) {
    encode_episode({"inbox", i, "w1", 0}, episode(i), m);
    char* saved = m.msg.experiment_id;
    m.msg.experiment_id = long_id.data();
    ASSERT_TRUE(w.write(m.msg));
    m.msg.experiment_id = saved;
  }
  ASSERT_TRUE(w.wait_for_acks(20.0));
  ASSERT_TRUE(collect_all(inbox, reader->get(), true, 3, [&](const Inbox::Arrival& a) {
    ASSERT_TRUE(a.decoded.has_value());
    EXPECT_FALSE(*a.decoded) << "an 8 MB id was accepted";
    EXPECT_GE(malloc_usable_size(a.sample.value.experiment_id), long_id.size())
        << "not deserialised into the pooled sample";
  }));
  EXPECT_EQ(inbox.deserialised(), 3u);
  write_ordinary(w, 3);
  std::size_t largest = 0;  // the largest id buffer an ordinary episode landed in
  ASSERT_TRUE(collect_all(inbox, reader->get(), true, 3, [&](const Inbox::Arrival& a) {
    ASSERT_TRUE(a.decoded.has_value() && *a.decoded) << a.decoded->error();
    largest = std::max(largest, malloc_usable_size(a.sample.value.experiment_id));
  }));
  EXPECT_EQ(inbox.deserialised(), 6u);
  EXPECT_LE(largest, Inbox::kKeptArrayBytes) << "the pool kept the long ids' buffers";
}

// A sender whose writer encodes XCDR2 (data representation QoS): the in-place reader reads only
// XCDR1, so Cyclone deserialises each such sample into the arrival's own sample, and it comes out
// whole all the same.
TEST(Inbox, ASampleInAnotherEncodingIsDeserialisedByCycloneAndComesOutWhole) {
  Pair p(kDomainXcdr2);
  ASSERT_TRUE(p.in && p.out);
  Inbox inbox;
  auto reader = open_inbox_reader(p, inbox);
  ASSERT_TRUE(reader) << reader.error();
  Xcdr2Writer w(p);
  ASSERT_TRUE(w.ready()) << "the XCDR2 writer never matched the learner's reader";
  constexpr std::uint64_t kEpisodes = 12;
  write_ordinary(w, kEpisodes);
  std::vector<int> seen(kEpisodes, 0);
  ASSERT_TRUE(collect_all(inbox, reader->get(), true, kEpisodes,
                          [&](const Inbox::Arrival& a) { expect_whole_from_the_pool(a, seen); }));
  for (int n : seen) EXPECT_EQ(n, 1);
  EXPECT_EQ(inbox.deserialised(), kEpisodes);
}

}  // namespace
}  // namespace activesense::learner
