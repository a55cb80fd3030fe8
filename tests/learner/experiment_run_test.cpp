// One experiment's run beside a real store (SQLite and payload files in a temporary directory):
// the same episode from two workers is counted once, so is a slow worker's late copy of an
// episode whose lease expired and was run again (the lease scheduler on a fake clock), episodes
// of a rolled-back transaction are open again after reload_batch(), and a bad configuration or
// experiment file is an error naming the field, never an exception.
#include "experiment_run.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "episode/batch.hpp"
#include "episode/episode_wire.hpp"
#include "lease_scheduler.hpp"
#include "submission.hpp"

namespace activesense::learner {
namespace {

namespace fs = std::filesystem;

constexpr const char* kConfig =
    R"({"name": "run", "seed": 4, "training": {"episodes_per_batch": 4, "max_batches": 2,
        "max_iterations": 4}})";

struct Bench {
  fs::path dir;
  std::unique_ptr<Store> store;
  std::unique_ptr<ExperimentRun> run;
  std::vector<EpisodeResult> episodes;  // the honest episodes of batch 0
  Bench() {
    dir = fs::temp_directory_path() /
          ("as-run-" + std::to_string(::getpid()) + "-" +
           ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir);
    fs::create_directories(dir);
    auto s = Store::open((dir / "samples.sqlite").string());
    EXPECT_TRUE(s) << s.error();
    store = std::move(s.value());
    const StoredExperiment e{wire::ExperimentId::parse("run").value(), kConfig, "",
                             wire::ExperimentState::kRunning,          "",      0};
    EXPECT_TRUE(store->add_experiment(e).value());
    auto r = ExperimentRun::start(e, 1);
    EXPECT_TRUE(r) << r.error();
    run = std::move(r.value());
    auto random = make_random_policy();
    episodes = run_episodes(run->config().episode, *random, run->config().seed, 0, 4, 1).value();
  }
  ~Bench() { fs::remove_all(dir); }

  // What the learner does with an arrival: check, store, count, end the lease. Without a
  // scheduler, the index is first ordered from the worker, as the learner would have.
  bool deliver(std::uint64_t index, const std::string& worker, LeaseScheduler* s = nullptr,
               LeaseScheduler::Leases* leases = nullptr) {
    if (!s) run->ordered({worker, 1, {index}});
    wire::EpisodeMessage m;
    encode_episode({"run", index, worker, 0}, episodes[index], m);
    const auto v = wire::decode_episode(m.msg);
    EXPECT_TRUE(v) << v.error();
    if (!v) return false;
    std::string why;
    EXPECT_EQ(run->check(v->facts, why), ExperimentRun::Verdict::kStore) << why;
    auto added = store->add_episode(v.value());
    EXPECT_TRUE(added) << added.error();
    if (!added.value()) return false;
    run->counted(v->facts, std::chrono::steady_clock::now());
    if (s) s->end_lease(*leases, index);
    return true;
  }
  std::vector<StoredEpisode> stored() { return store->episodes(run->stored.id, 0, 100).value(); }
};

LeaseScheduler::TimePoint at(double s) {
  return LeaseScheduler::TimePoint(std::chrono::duration_cast<LeaseScheduler::TimePoint::duration>(
      std::chrono::duration<double>(s)));
}

TEST(ExperimentRun, TheSameEpisodeFromTwoWorkersIsCountedOnce) {
  Bench b;
  ASSERT_TRUE(b.deliver(1, "a"));
  EXPECT_FALSE(b.deliver(1, "b"));
  EXPECT_EQ(b.run->stored_in_batch(), 1u);
  EXPECT_EQ(b.run->episodes_stored(), 1u);
  const auto rows = b.stored();
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_EQ(rows[0].worker_id, "a");
}

TEST(ExperimentRun, ASlowWorkersLateCopyAndTheReissuedCopyAreCountedOnce) {
  Bench b;
  LeaseScheduler s({3, 60, 1, 2}, 1);
  LeaseScheduler::Leases& leases = b.run->leases;
  const auto stored = [&](std::uint64_t i) { return b.run->is_stored(i); };
  const auto anyone = [](const std::string&) { return true; };
  s.heard_from("slow", at(0));
  auto o = s.plan(leases, b.run->scan_from(), b.run->batch_end(), stored, at(0), anyone);
  ASSERT_EQ(o.size(), 1u);
  s.sent(leases, o[0], at(0));
  b.run->ordered(o[0]);
  ASSERT_EQ(o[0].indices, std::vector<std::uint64_t>{0});
  for (int t = 1; t <= 61; ++t) {  // both alive; the slow one's episode takes 61 s
    s.heard_from("slow", at(t));
    s.heard_from("fast", at(t));
    s.expire(leases, at(t));
  }
  auto again = s.plan(leases, b.run->scan_from(), b.run->batch_end(), stored, at(61), anyone);
  std::vector<std::uint64_t> reissued;
  for (const auto& order : again) {
    s.sent(leases, order, at(61));
    b.run->ordered(order);
    if (order.worker == "fast") reissued = order.indices;
  }
  ASSERT_FALSE(reissued.empty());
  ASSERT_EQ(reissued[0], 0u);  // the expired index is the lowest open one
  ASSERT_TRUE(b.deliver(0, "fast", &s, &leases));
  EXPECT_FALSE(b.deliver(0, "slow", &s, &leases));  // the late copy: dropped by the store's key
  EXPECT_EQ(b.run->stored_in_batch(), 1u);
  ASSERT_EQ(b.stored().size(), 1u);
  EXPECT_EQ(b.stored()[0].worker_id, "fast");
  EXPECT_EQ(leases.count(0), 0u);
}

// Isolation: whatever a sample claims, only an order of this run makes its worker, index and
// policy version true together. What no order asked for is kUnordered (never stored, counted
// apart from the rejected: an honest worker sends it after a learner restart).
TEST(ExperimentRun, ASampleNoOrderOfThisRunAskedForIsNotStoredWithTheReason) {
  Bench b;
  const auto verdict = [&](std::uint64_t index, const std::string& worker, std::int64_t version,
                           std::string& why) {
    wire::EpisodeMessage m;
    encode_episode({"run", index, worker, version}, b.episodes[index], m);
    const auto v = wire::decode_episode(m.msg);
    EXPECT_TRUE(v) << v.error();
    return b.run->check(v->facts, why);
  };
  std::string why;
  EXPECT_EQ(verdict(0, "a", 0, why), ExperimentRun::Verdict::kUnordered);  // nobody was ordered
  EXPECT_NE(why.find("no order of this learner asked for it"), std::string::npos) << why;
  b.run->ordered({"a", 7, {0, 1}});
  EXPECT_EQ(verdict(0, "mallory", 0, why), ExperimentRun::Verdict::kUnordered);  // a's order
  EXPECT_NE(why.find("ordered from another worker"), std::string::npos) << why;
  EXPECT_EQ(verdict(2, "a", 0, why), ExperimentRun::Verdict::kUnordered);  // not in a's order
  EXPECT_EQ(verdict(1, "a", 0, why), ExperimentRun::Verdict::kStore) << why;
  // Another worker ordered the same index later (a re-issue): both may deliver it.
  b.run->ordered({"b", 8, {0}});
  EXPECT_EQ(verdict(0, "b", 0, why), ExperimentRun::Verdict::kStore) << why;
  EXPECT_EQ(verdict(0, "a", 0, why), ExperimentRun::Verdict::kStore) << why;
}

TEST(ExperimentRun, ASampleUnderAnotherVersionThanItsOrderIsNotStored) {
  Bench b;
  for (std::uint64_t i = 0; i < 4; ++i) ASSERT_TRUE(b.deliver(i, "a"));
  auto learned = b.run->complete_batch(*b.store);
  ASSERT_TRUE(learned && learned->has_value());
  ASSERT_EQ(b.run->trainer().policy_version(), 1);
  b.run->ordered({"a", 9, {4}});  // under version 1
  EpisodeResult e = b.episodes[0];
  e.seed = episode_seed(b.run->config().seed, 4);
  for (const std::int64_t version : {0, 1}) {
    wire::EpisodeMessage m;
    encode_episode({"run", 4, "a", version}, e, m);
    const auto v = wire::decode_episode(m.msg);
    ASSERT_TRUE(v) << v.error();
    std::string why;
    const auto verdict = b.run->check(v->facts, why);
    if (version == 0) {  // a stale version: the order said 1
      EXPECT_EQ(verdict, ExperimentRun::Verdict::kUnordered);
      EXPECT_NE(why.find("that worker's order named another policy version"), std::string::npos)
          << why;
    } else {
      EXPECT_EQ(verdict, ExperimentRun::Verdict::kStore) << why;
    }
  }
}

TEST(ExperimentRun, EpisodesOfARolledBackTransactionAreOpenAgainAfterReload) {
  Bench b;
  ASSERT_TRUE(b.deliver(0, "a"));  // committed (autocommit)
  ASSERT_TRUE(b.store->begin());
  ASSERT_TRUE(b.deliver(1, "a"));
  ASSERT_TRUE(b.deliver(2, "a"));
  EXPECT_EQ(b.run->stored_in_batch(), 3u);
  EXPECT_TRUE(b.run->uncommitted);
  ASSERT_TRUE(b.store->rollback());
  ASSERT_TRUE(b.run->reload_batch(*b.store));
  EXPECT_EQ(b.run->stored_in_batch(), 1u);
  EXPECT_FALSE(b.run->is_stored(1));
  EXPECT_FALSE(b.run->uncommitted);
  EXPECT_EQ(b.run->scan_from(), 1u);  // index 1 is handed out again
  // Delivered again, they count once each, and the batch completes from the store.
  ASSERT_TRUE(b.deliver(1, "b"));
  ASSERT_TRUE(b.deliver(2, "b"));
  ASSERT_TRUE(b.deliver(3, "b"));
  ASSERT_TRUE(b.run->batch_complete());
  // The accounting holds the batch's indices [0, 4) only: its edges, and nothing beyond them.
  EXPECT_TRUE(b.run->is_stored(0));
  EXPECT_TRUE(b.run->is_stored(3));
  EXPECT_FALSE(b.run->is_stored(4));
  EXPECT_FALSE(b.run->is_stored(~std::uint64_t{0}));
  auto outcome = b.run->complete_batch(*b.store);
  ASSERT_TRUE(outcome) << outcome.error();
  ASSERT_TRUE(outcome->has_value());
  EXPECT_EQ((*outcome)->report.batch, 0);
  EXPECT_EQ(b.run->trainer().next_batch(), 1);
  EXPECT_EQ(b.run->stored_in_batch(), 0u);
  for (std::uint64_t i = 0; i < 8; ++i) EXPECT_FALSE(b.run->is_stored(i)) << i;
  EXPECT_EQ(b.run->scan_from(), 4u);  // the next batch starts empty
}

TEST(ExperimentRun, OnlyIndicesOfTheCurrentBatchAreCounted) {
  // check() stores nothing else; counted() given one anyway changes no count.
  Bench b;
  ASSERT_TRUE(b.deliver(2, "a"));
  wire::EpisodeFacts outside{"run", 4, "a", 0};
  b.run->counted(outside, std::chrono::steady_clock::now());
  outside.episode_index = ~std::uint64_t{0};
  b.run->counted(outside, std::chrono::steady_clock::now());
  EXPECT_EQ(b.run->stored_in_batch(), 1u);
  EXPECT_FALSE(b.run->is_stored(4));
  EXPECT_FALSE(b.run->batch_complete());
  // A copy of a counted index counts once.
  b.run->counted({"run", 2, "b", 0}, std::chrono::steady_clock::now());
  EXPECT_EQ(b.run->stored_in_batch(), 1u);
  EXPECT_EQ(b.run->scan_from(), 0u);
  ASSERT_TRUE(b.deliver(0, "a"));
  ASSERT_TRUE(b.deliver(1, "a"));
  EXPECT_EQ(b.run->scan_from(), 3u);
}

TEST(ExperimentRun, ABatchTheStoreHoldsOnlyPartlyIsNotLearnedFrom) {
  Bench b;
  ASSERT_TRUE(b.store->begin());
  for (std::uint64_t i = 0; i < 4; ++i) ASSERT_TRUE(b.deliver(i, "a"));
  ASSERT_TRUE(b.store->rollback());  // memory ran ahead of the store
  ASSERT_TRUE(b.run->batch_complete());
  auto outcome = b.run->complete_batch(*b.store);
  ASSERT_TRUE(outcome) << outcome.error();
  EXPECT_FALSE(outcome->has_value());
  EXPECT_EQ(b.run->trainer().next_batch(), 0);
  EXPECT_EQ(b.run->stored_in_batch(), 0u);  // follows the store
}

TEST(ExperimentRun, ABadConfigurationIsAnErrorNamingTheField) {
  const auto start = [](const std::string& config, const std::string& warm = "") {
    const StoredExperiment e{wire::ExperimentId::parse("bad").value(), config, warm,
                             wire::ExperimentState::kRunning,          "",     0};
    return ExperimentRun::start(e, 1);
  };
  auto zero = start(R"({"name": "bad", "training": {"episodes_per_batch": 0}})");
  ASSERT_FALSE(zero);
  EXPECT_NE(zero.error().find("episodes_per_batch"), std::string::npos) << zero.error();
  auto seed = start(R"({"name": "bad", "seed": "four"})");
  ASSERT_FALSE(seed);
  EXPECT_NE(seed.error().find("seed"), std::string::npos) << seed.error();
  auto junk = start("{not json");
  ASSERT_FALSE(junk);
  EXPECT_NE(junk.error().find("JSON"), std::string::npos) << junk.error();
  auto warm = start(R"({"name": "bad"})", R"({"weights": "no"})");
  ASSERT_FALSE(warm);
  EXPECT_NE(warm.error().find("warm start"), std::string::npos) << warm.error();
}

TEST(Submission, AFileNamesItsIdOrIsRefusedWithTheFieldNamed) {
  const fs::path dir = fs::temp_directory_path() / ("as-sub-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const auto file = [&](const std::string& name, const std::string& text) {
    std::ofstream(dir / name) << text;
    return (dir / name).string();
  };
  auto good = submission_from_file(file("stem.json", R"({"seed": 3})"));
  ASSERT_TRUE(good) << good.error();
  EXPECT_EQ(good->id.str(), "stem");  // no "name": the file's stem
  EXPECT_FALSE(submission_from_file(file("bad stem.json", R"({"seed": 3})")));
  auto five = submission_from_file(file("five.json", R"({"name": 5})"));
  ASSERT_FALSE(five);
  EXPECT_NE(five.error().find("name must be a string"), std::string::npos) << five.error();
  auto up = submission_from_file(file("up.json", R"({"name": "../../x"})"));
  ASSERT_FALSE(up);
  EXPECT_NE(up.error().find("name"), std::string::npos) << up.error();
  auto abs = submission_from_file(file("abs.json", R"({"name": "/tmp/x"})"));
  ASSERT_FALSE(abs);
  auto bad = submission_from_file(
      file("bad.json", R"({"name": "ok", "training": {"episodes_per_batch": -1}})"));
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().find("episodes_per_batch"), std::string::npos) << bad.error();
  EXPECT_FALSE(submission_from_file((dir / "missing.json").string()));
  EXPECT_FALSE(submission_from_file(file("list.json", "[1, 2]")));
  fs::remove_all(dir);
}

TEST(Submission, TheSameExperimentIsEqualJsonAndAnythingElseDiffers) {
  const StoredExperiment stored{wire::ExperimentId::parse("s").value(),
                                R"({"name": "s", "seed": 1})",
                                "",
                                wire::ExperimentState::kRunning,
                                "",
                                0};
  const auto again = [&](const std::string& config, const std::string& warm = "") {
    return same_experiment(stored, {stored.id, config, warm});
  };
  EXPECT_TRUE(again(R"({"seed":1,
                        "name":"s"})"));
  EXPECT_FALSE(again(R"({"name": "s", "seed": 2})"));
  EXPECT_FALSE(again(R"({"name": "s", "seed": 1})", R"({"weights": []})"));
  EXPECT_FALSE(again("not json"));
}

}  // namespace
}  // namespace activesense::learner
