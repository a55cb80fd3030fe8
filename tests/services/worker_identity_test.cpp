// Who sent a worker's samples and beats, against Cyclone DDS on loopback (DDS domains 60-63, 65,
// used by no other test). A worker identity writing beats keyed with another worker's id cannot displace
// that worker's beat (service::WorkerBeats reads each worker's partition with a reader of its own;
// the shared reader of every partition, the design before, loses the beat); a sample taken after
// its writer is gone still names its sender (dds::WriterPartitions records writers when they are
// matched; looked up at take time, the sender was unknown and the sample rejected). In services:
// under a flood of forged beats a real worker stays live for the API and the learner and runs the
// experiment; a worker that exits right after writing has every episode stored while a forged
// one is still rejected.
#include <cmath>
#include <iostream>
#include <thread>

#include "episode/batch.hpp"
#include "service_harness.hpp"
#include "support/eventually.hpp"
#include "worker_beats.hpp"

#include "api_metrics.hpp"  // after the harness (Eigen before httplib)

namespace activesense::service_test {
namespace {

constexpr testing_support::Eventually eventually{30, std::chrono::milliseconds(10)};

bool make_certs(const Fixture& f, const std::string& dir, std::vector<std::string> args = {}) {
  args.insert(args.begin(), {ACTIVESENSE_MAKE_CERTS, f.path(dir)});
  Process p("/bin/bash", args, f.path("make-certs.log"));
  return p.wait(60) == 0;
}

dds::DomainOptions options(int domain, const Fixture* f = nullptr, const std::string& dir = "",
                           const std::string& role = "") {
  dds::DomainOptions o;
  o.domain_id = static_cast<std::uint32_t>(domain);
  if (f != nullptr) o.security = {f->path(dir), role, "", ""};
  return o;
}

std::unique_ptr<dds::Participant> participant(const dds::DomainOptions& o) {
  auto p = dds::Participant::create(o);
  EXPECT_TRUE(p) << p.error();
  return p ? std::move(p.value()) : nullptr;
}

struct Beat {
  std::string process_id;
  std::uint64_t sequence_number = 0;
  std::string sender;
  bool operator==(const Beat&) const = default;
};

// What a reader holds, left in it (dds_read): the cache a later take would find.
std::vector<Beat> peek(dds_entity_t reader) {
  void* buf[64] = {nullptr};
  dds_sample_info_t info[64];
  const dds_return_t n = dds_read(reader, buf, info, 64, 64);
  std::vector<Beat> out;
  for (int i = 0; i < n; ++i)
    if (info[i].valid_data) {
      const auto* m = static_cast<const activesense_msg_Heartbeat*>(buf[i]);
      out.push_back({m->process_id, m->sequence_number, ""});
    }
  if (n > 0) dds_return_loan(reader, buf, n);
  return out;
}

bool has(const std::vector<Beat>& beats, const Beat& b) {
  return std::find(beats.begin(), beats.end(), b) != beats.end();
}

activesense_msg_Heartbeat beat(const std::string& id, std::uint64_t n) {
  activesense_msg_Heartbeat m{};
  m.process_id = const_cast<char*>(id.c_str());
  m.role = const_cast<char*>("worker");
  m.sequence_number = n;
  return m;
}

TEST(WorkerIdentity, ABeatKeyedWithAnotherWorkersIdCannotDisplaceThatWorkersBeat) {
  constexpr int kDomain = 60;
  // Without DDS Security: one process holds a participant per worker, and Cyclone 0.10.2 gives
  // every secure participant of a process the permissions of the first. What the secure mode adds
  // (worker-0 may write in its own partition alone) is secure_mode_test's; here worker-0 writes in
  // its own partition, as its identity may.
  auto learner = participant(options(kDomain));
  auto w0 = participant(options(kDomain));
  auto w1 = participant(options(kDomain));
  ASSERT_TRUE(learner && w0 && w1);
  // The design before: one reader of every worker's partition.
  auto shared = dds::open_reader<activesense_msg_Heartbeat>(*learner, {}, wire::kWorkerPartitions);
  ASSERT_TRUE(shared) << shared.error();
  auto beats = service::WorkerBeats::open(*learner);
  ASSERT_TRUE(beats) << beats.error();
  auto out0 = dds::open_writer<activesense_msg_Heartbeat>(*w0, wire::worker_partition("worker-0"));
  auto out1 = dds::open_writer<activesense_msg_Heartbeat>(*w1, wire::worker_partition("worker-1"));
  ASSERT_TRUE(out0) << out0.error();
  ASSERT_TRUE(out1) << out1.error();
  std::vector<Beat> got;
  const auto take = [&] {
    return beats->take([&](const activesense_msg_Heartbeat& m, const std::string& sender) {
      got.push_back({m.process_id, m.sequence_number, sender});
    });
  };
  // Each writer matched by the shared reader, WorkerBeats' reader of every partition and the
  // reader of its own partition (made by take() once the writer is discovered).
  ASSERT_TRUE(eventually([&] {
    EXPECT_TRUE(take());
    return out0->matched_readers() == 3 && out1->matched_readers() == 3 &&
           beats->matched_writers("worker-0") == 1 && beats->matched_writers("worker-1") == 1;
  })) << out0->matched_readers()
      << " " << out1->matched_readers();
  EXPECT_EQ(beats->workers(), (std::set<std::string>{"worker-0", "worker-1"}));

  // worker-1's real beat, then worker-0's beats under worker-1's id from its own partition.
  ASSERT_TRUE(out1->write(beat("worker-1", 1)));
  ASSERT_TRUE(eventually([&] { return has(peek(shared->get()), {"worker-1", 1, ""}); }));
  for (std::uint64_t n = 100; n < 200; ++n) ASSERT_TRUE(out0->write(beat("worker-1", n)));
  ASSERT_TRUE(eventually([&] { return has(peek(shared->get()), {"worker-1", 199, ""}); }));
  // The shared reader's cache kept one beat per key: the forged one; worker-1's is gone.
  const auto left = peek(shared->get());
  EXPECT_EQ(left.size(), 1u);
  EXPECT_FALSE(has(left, {"worker-1", 1, ""}));

  // Through WorkerBeats, worker-1's beat is there with its sender, and the forgery with its own.
  ASSERT_TRUE(eventually([&] {
    EXPECT_TRUE(take());
    return has(got, {"worker-1", 199, "worker-0"});
  }));
  EXPECT_TRUE(has(got, {"worker-1", 1, "worker-1"}));
  for (const Beat& b : got) EXPECT_TRUE(b.sender == "worker-0" || b.sender == "worker-1");
  // Each beat once: the reader of every partition leaves a worker with a reader of its own alone.
  EXPECT_EQ(std::count(got.begin(), got.end(), Beat{"worker-1", 1, "worker-1"}), 1);

  // A worker whose writer goes loses its reader; one that comes back gets one again.
  out1 = dds::open_writer<activesense_msg_Heartbeat>(*w0, wire::worker_partition("worker-0"));
  ASSERT_TRUE(out1);
  w1.reset();
  ASSERT_TRUE(eventually([&] {
    EXPECT_TRUE(take());
    return beats->workers() == std::set<std::string>{"worker-0"};
  }));
  EXPECT_FALSE(beats->overflowed());
}

// The review of #17: a worker beating under ever-new ids from its own partition left one instance
// per id in WorkerBeats' readers for as long as its writer lived (200,000 ids: +160 MB). Bounded
// now: the shared reader keeps at most kSharedReaderKeys ids, a worker's own reader
// kOwnReaderKeys, and an honest worker beating meanwhile is still heard, under its own name.
TEST(WorkerIdentity, InventedHeartbeatKeysAreBoundedAndAnHonestWorkerIsStillHeard) {
  constexpr int kDomain = 65;
  constexpr int kKeys = 3 * service::WorkerBeats::kSharedReaderKeys;
  auto learner = participant(options(kDomain));
  auto w0 = participant(options(kDomain));
  auto w1 = participant(options(kDomain));
  ASSERT_TRUE(learner && w0 && w1);
  auto beats = service::WorkerBeats::open(*learner);
  ASSERT_TRUE(beats) << beats.error();
  auto out0 = dds::open_writer<activesense_msg_Heartbeat>(*w0, wire::worker_partition("worker-0"));
  auto out1 = dds::open_writer<activesense_msg_Heartbeat>(*w1, wire::worker_partition("worker-1"));
  ASSERT_TRUE(out0 && out1);
  std::vector<Beat> got;
  const auto take = [&] {
    return beats->take([&](const activesense_msg_Heartbeat& m, const std::string& sender) {
      if (std::string(m.process_id).rfind("invented-", 0) != 0)
        got.push_back({m.process_id, m.sequence_number, sender});
    });
  };
  ASSERT_TRUE(eventually([&] {
    EXPECT_TRUE(take());
    return beats->matched_writers("worker-0") == 1 && beats->matched_writers("worker-1") == 1 &&
           out0->matched_readers() == 2 && out1->matched_readers() == 2;
  }));
  std::vector<std::string> ids;
  for (int n = 0; n < kKeys; ++n) ids.push_back("invented-" + std::to_string(n));
  for (int n = 0; n < kKeys; ++n) {
    ASSERT_TRUE(out0->write(beat(ids[n], static_cast<std::uint64_t>(n))));
    if (n % 100 == 99) {
      EXPECT_TRUE(take());  // the learner keeps up, as it does
    }
  }
  ASSERT_TRUE(out1->write(beat("worker-1", 7)));
  ASSERT_TRUE(eventually([&] {
    EXPECT_TRUE(take());
    return has(got, {"worker-1", 7, "worker-1"});
  }));
  // What the readers still hold of the invented ids, every sample taken (a lookup finds a key
  // that any reader of this participant holds: all of them without the bounds).
  int held = 0;
  for (const std::string& id : ids) {
    const auto key = beat(id, 0);
    held += dds_lookup_instance(beats->get(), &key) != DDS_HANDLE_NIL;
  }
  std::cout << kKeys << " invented ids: the readers hold " << held << "\n";
  EXPECT_GT(held, 0);  // the lookup does find what a reader holds
  EXPECT_LE(held, service::WorkerBeats::kSharedReaderKeys + service::WorkerBeats::kOwnReaderKeys);
  // worker-1 is heard once per beat, under its own name only.
  for (const Beat& b : got) EXPECT_EQ(b.sender, b.process_id);
}

TEST(WorkerIdentity, ASampleTakenAfterItsWriterIsGoneStillNamesItsSender) {
  constexpr int kDomain = 61;
  auto reader_side = participant(options(kDomain));
  auto writer_side = participant(options(kDomain));
  ASSERT_TRUE(reader_side && writer_side);
  dds::WriterPartitions recorded;  // told of each writer when it is matched
  auto with = dds::open_reader<activesense_msg_EpisodeResult>(*reader_side, {},
                                                              wire::kWorkerPartitions, &recorded);
  auto without =
      dds::open_reader<activesense_msg_EpisodeResult>(*reader_side, {}, wire::kWorkerPartitions);
  ASSERT_TRUE(with && without);
  auto out =
      dds::open_writer<activesense_msg_EpisodeResult>(*writer_side, wire::worker_partition("w1"));
  ASSERT_TRUE(out);
  ASSERT_TRUE(eventually([&] { return out->matched_readers() == 2; }));
  constexpr int kEpisodes = 20;
  wire::EpisodeMessage m;
  for (int i = 0; i < kEpisodes; ++i) {
    EpisodeResult r;
    r.states.resize(2);
    r.actions = {SensingAction::kLookAtBall};
    r.rewards = {-5.05};
    encode_episode({"gone", static_cast<std::uint64_t>(i), "w1", 0}, r, m);
    ASSERT_TRUE(out->write(m.msg));
  }
  ASSERT_TRUE(out->wait_for_acks(10.0));
  writer_side.reset();  // the writer and its participant are gone before anything is taken
  const auto unmatched = [](dds_entity_t r) {
    dds_subscription_matched_status_t s{};
    return dds_get_subscription_matched_status(r, &s) == 0 && s.current_count == 0;
  };
  ASSERT_TRUE(eventually([&] { return unmatched(with->get()) && unmatched(without->get()); }));

  int named = 0, taken = 0;
  with->take(
      [&](const activesense_msg_EpisodeResult&, const dds_sample_info_t& info) {
        ++taken;
        const auto p = recorded.find(with->get(), info.publication_handle);
        named += p && wire::worker_of_partition(*p) == "w1";
      },
      256);
  EXPECT_EQ(taken, kEpisodes);
  EXPECT_EQ(named, kEpisodes);
  // Looked up only when taken, as before: the writer is unknown by then.
  dds::WriterPartitions looked_up;
  int unknown = 0;
  taken = 0;
  without->take(
      [&](const activesense_msg_EpisodeResult&, const dds_sample_info_t& info) {
        ++taken;
        unknown += !looked_up.find(without->get(), info.publication_handle);
      },
      256);
  EXPECT_EQ(taken, kEpisodes);
  EXPECT_EQ(unknown, kEpisodes);
}

TEST(WorkerIdentity, UnderAFloodOfForgedBeatsARealWorkerStaysLiveAndRunsTheExperiment) {
  constexpr int kDomain = 62;
  // Unpaced (some 16,000 forged beats a second) in the release build, where the learner keeps up
  // and the old shared-reader design failed 2–3 runs in 5. Under ASan or TSan, decrypting that
  // many starved the learner's receive thread on two loaded cores (worker-1 unheard for 1.5 s in
  // a CI-like run, with the fix in place): there about 2,000 a second and a beat every 0.5 s, a
  // check of staying live, not of the mechanism, which ABeatKeyedWithAnotherWorkersId* shows in
  // every build.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  constexpr bool kSanitized = true;
#else
  constexpr bool kSanitized = false;
#endif
  constexpr std::uint64_t kFloodPause = kSanitized ? 2 : 1000;  // writes between 1 ms pauses
  Fixture f("flood", kDomain);
  ASSERT_TRUE(make_certs(f, "certs", {"--workers", "2"})) << f.log("make-certs.log");
  const std::string config = f.write("flood.json", R"({"evaluation": {"enabled": false},
      "name": "flood", "seed": 7, "training": {"episodes_per_batch": 16, "max_batches": 3,
      "max_iterations": 4}})");
  const auto expected = train_weights(f, config);
  ASSERT_FALSE(expected.empty());
  Process api(
      ACTIVESENSE_API,
      {"--listen", "127.0.0.1:0", "--port-file", f.path("api.port"), "--db", f.path("api.sqlite"),
       "--domain", f.domain, "--dds-security-dir", f.path("certs/api")},
      f.path("api.log"));
  // worker-0's identity floods beats under worker-1's id from its own partition (all it may
  // write) from before worker-1 starts until the experiment is over.
  auto forger = participant(options(kDomain, &f, "certs/workers/worker-0", "worker"));
  ASSERT_TRUE(forger);
  auto forged =
      dds::open_writer<activesense_msg_Heartbeat>(*forger, wire::worker_partition("worker-0"));
  ASSERT_TRUE(forged) << forged.error();
  // Nor may it write in a partition pattern that every worker's reader would match (common/dds
  // refuses wildcards in writers' partitions; here past it, through Cyclone).
  for (const char* pattern : {"activesense.worker.*", "activesense.worker.worker-?", "*"}) {
    dds_qos_t* q = dds_create_qos();
    dds_qset_partition1(q, pattern);
    const dds_entity_t pub = dds_create_publisher(forger->get(), q, nullptr);
    dds_delete_qos(q);
    ASSERT_GT(pub, 0);
    auto topic =
        forger->topic(&activesense_msg_Heartbeat_desc, dds::Topic<activesense_msg_Heartbeat>::name,
                      dds::Topic<activesense_msg_Heartbeat>::qos);
    ASSERT_TRUE(topic);
    const dds_entity_t w = dds_create_writer(pub, topic.value(), nullptr, nullptr);
    EXPECT_EQ(w, DDS_RETCODE_NOT_ALLOWED_BY_SECURITY) << pattern;
    dds_delete(pub);
  }
  std::atomic<bool> stop{false};
  std::atomic<std::uint64_t> sent{0};
  std::thread flood([&] {
    for (std::uint64_t n = 0; !stop.load(); ++n) {
      if (forged->write(beat("worker-1", n))) sent.fetch_add(1);
      if (n % kFloodPause == kFloodPause - 1)
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  });
  // A learner that drops a worker 1.5 s after its last beat, a worker beating every second: one
  // displaced beat would make it fall silent (every 0.5 s under the sanitizers: three in a row).
  auto learner = f.learner(config, "state", {"--dds-security-dir", f.path("certs/learner")});
  Process worker(ACTIVESENSE_WORKER,
                 {"--domain", f.domain, "--id", "worker-1", "--heartbeat-interval-s",
                  kSanitized ? "0.5" : "1",
                  "--dds-security-dir", f.path("certs/workers/worker-1")},
                 f.path("worker-1.log"));
  ASSERT_TRUE(eventually([&] {
    return api_metrics(f).find("activesense_processes_live{role=\"worker\"} 1\n") !=
           std::string::npos;
  })) << f.log("api.log");
  // From then on the API sees worker-1 live at every look, until the learner is done.
  int looks = 0, live = 0;
  int code = -1;
  while (code < 0) {
    const std::string m = api_metrics(f);
    if (!m.empty()) {
      ++looks;
      live += m.find("activesense_processes_live{role=\"worker\"} 1\n") != std::string::npos;
    }
    code = learner->wait(0.2);
    if (looks > 600) break;  // two minutes
  }
  stop = true;
  flood.join();
  ASSERT_EQ(code, 0) << f.log("learner.log");
  std::cerr << "forged beats sent: " << sent.load() << "; API looks: " << looks
            << ", worker-1 live at " << live << "\n";
  EXPECT_GT(sent.load(), 1000u);
  EXPECT_GT(looks, 0);
  EXPECT_EQ(live, looks) << f.log("api.log");
  const std::string log = f.log("learner.log");
  EXPECT_EQ(log.find("worker 'worker-1' fell silent"), std::string::npos) << log;
  EXPECT_NE(log.find("refused heartbeats of 'worker-1' (role worker) sent by worker 'worker-0'"),
            std::string::npos)
      << log;
  const auto s = status_of(f, "state", "flood");
  EXPECT_EQ(s["state"], "SUCCEEDED");
  EXPECT_EQ(s["rejected_samples"], 0);
  EXPECT_EQ(weights_of(f.path("state/experiments/flood/policy.json")), expected);
  const auto rows = stored_episodes(f.path("state/samples.sqlite"), "flood");
  expect_every_index_once(rows, 48);
  for (const auto& [index, by] : rows) EXPECT_EQ(by, "worker-1") << index;
  worker.terminate();
  EXPECT_EQ(worker.wait(30), 0) << f.log("worker-1.log");
  api.terminate();
  EXPECT_EQ(api.wait(30), 0) << f.log("api.log");
}

TEST(WorkerIdentity, AWorkerThatExitsRightAfterWritingHasEveryEpisodeStored) {
  constexpr int kDomain = 63;
  constexpr std::size_t kUnordered = 1000;
  Fixture f("exits", kDomain);
  const std::string config = f.write("exits.json", R"({"evaluation": {"enabled": false},
      "name": "exits", "seed": 5, "training": {"episodes_per_batch": 8, "max_batches": 1,
      "max_iterations": 4}})");
  auto learner = f.learner(config, "state", {"--episodes-per-order", "1"});
  // Plays worker w1: beats until it holds orders, then writes samples no order asked for, the
  // ordered episodes and one under w2's name, and deletes its participant at once (the writer
  // lingers only for the acknowledgements).
  std::vector<std::uint64_t> ordered;
  {
    auto p = participant(options(kDomain));
    ASSERT_TRUE(p);
    auto beats = dds::open_writer<activesense_msg_Heartbeat>(*p, wire::worker_partition("w1"));
    auto orders = dds::open_reader<activesense_msg_WorkOrder>(*p, {}, wire::worker_partition("w1"));
    auto episodes =
        dds::open_writer<activesense_msg_EpisodeResult>(*p, wire::worker_partition("w1"));
    ASSERT_TRUE(beats && orders && episodes);
    std::uint64_t n = 0;
    ASSERT_TRUE(eventually([&] {
      EXPECT_TRUE(beats->write(beat("w1", ++n)));
      orders->take([&](const activesense_msg_WorkOrder& m) {
        auto d = wire::decode_work_order(m);
        ASSERT_TRUE(d) << d.error();
        for (const auto i : d->episode_indices) ordered.push_back(i);
      });
      return ordered.size() >= 2 && episodes->matched_readers() > 0;
    })) << f.log("learner.log");
    wire::EpisodeMessage m;
    const auto send = [&](std::uint64_t i, const std::string& as) {
      EpisodeResult r;
      r.seed = episode_seed(5, i);
      r.states.resize(3);
      r.actions = {SensingAction::kLookAtBall, SensingAction::kLookAtMarker1};
      r.rewards = {-0.05, -5.05};
      r.outcome = Outcome::kLostBall;
      encode_episode({"exits", i, as, 0}, r, m);
      ASSERT_TRUE(episodes->write(m.msg));
    };
    // First (while its two orders are open, so no other is sent to it) a flood of samples no order
    // asked for: the batch's other indices in turn (right seeds).
    std::vector<std::uint64_t> others;
    for (std::uint64_t i = 0; i < 8; ++i)
      if (std::find(ordered.begin(), ordered.end(), i) == ordered.end()) others.push_back(i);
    ASSERT_GT(others.size(), 1u);
    for (std::size_t k = 0; k < kUnordered; ++k) send(others[k % others.size()], "w1");
    for (const auto i : ordered) send(i, "w1");
    send(ordered.front(), "w2");  // a forged report: w2's name from w1's partition
    episodes->flush();
  }  // w1 is gone
  ASSERT_TRUE(wait_status(f, "state", "exits", [&](const nlohmann::json& s) {
    return s["episodes_stored"].get<std::size_t>() + s["rejected_samples"].get<std::size_t>() +
               s["unordered_samples"].get<std::size_t>() >=
           ordered.size() + 1 + kUnordered;
  })) << f.log("learner.log");
  const auto s = status_of(f, "state", "exits");
  EXPECT_EQ(s["episodes_stored"], ordered.size()) << f.log("learner.log");
  EXPECT_EQ(s["rejected_samples"], 1) << f.log("learner.log");
  EXPECT_EQ(s["unordered_samples"], kUnordered);
  const std::string log = f.log("learner.log");
  EXPECT_NE(log.find("worker_id 'w2' sent by worker 'w1'"), std::string::npos) << log;
  EXPECT_EQ(log.find("a writer in no worker's partition"), std::string::npos) << log;
  // The flood's lines: its 1st, 10th, 100th and 1000th, the last with its count.
  std::size_t lines = 0;
  for (std::size_t at = log.find("not stored (late or unordered)"); at != std::string::npos;
       at = log.find("not stored (late or unordered)", at + 1))
    ++lines;
  EXPECT_EQ(lines, 4u) << log;
  EXPECT_NE(log.find("no order of this learner asked for it (1000 times)"), std::string::npos)
      << log;
  learner->terminate();
  EXPECT_EQ(learner->wait(30), 0) << f.log("learner.log");
}

}  // namespace
}  // namespace activesense::service_test
