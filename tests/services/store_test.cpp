// The learner's store on real SQLite and payload files in a temporary directory: episodes come
// back bit for bit after a reopen, duplicates keep neither a row nor bytes, a rolled-back
// transaction leaves nothing (rows and payload bytes), a payload write that fails (a full disk:
// the payload file is /dev/full) rolls back, rows whose payload bytes are missing are dropped at
// open, states are stored by their names, claims, reports (with policy and warm start) and
// evaluations come back, and a schema-4 store is migrated to schema 5 with its rows kept.
#include "store.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <string>

#include "episode/batch.hpp"
#include "episode/episode_wire.hpp"
#include "wire/topics.hpp"

namespace activesense::learner {
namespace {

namespace fs = std::filesystem;

struct TempDir {
  fs::path path;
  TempDir() {
    path = fs::temp_directory_path() /
           ("as-store-" + std::to_string(::getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
};

std::vector<EpisodeResult> some_episodes() {
  EpisodeConfig cfg;
  auto policy = make_always_policy(SensingAction::kLookAtBall);
  return run_episodes(cfg, *policy, 5, 0, 4, 1).value();
}

wire::ExperimentId id(const char* text) { return wire::ExperimentId::parse(text).value(); }

StoredExperiment experiment(const char* text) {
  return {id(text), "{}", "", wire::ExperimentState::kRunning, "", 0};
}

// A store with experiment "x" in it (episodes are stored under an accepted experiment).
Result<std::unique_ptr<Store>> open_with_x(const std::string& db) {
  auto s = Store::open(db);
  if (s) {
    auto added = s.value()->add_experiment(experiment("x"));
    if (!added) return Result<std::unique_ptr<Store>>::failure(added.error());
  }
  return s;
}

Result<bool> add(Store& s, const EpisodeResult& e, std::uint64_t index) {
  wire::EpisodeMessage m;
  encode_episode({"x", index, "w", 0}, e, m);
  return s.add_episode(wire::view_of(m));
}

void expect_same(const EpisodeResult& a, const EpisodeResult& b) {
  ASSERT_EQ(a.states.size(), b.states.size());
  for (std::size_t t = 0; t < a.states.size(); ++t) {
    double fa[wire::kStateWidth], fb[wire::kStateWidth];
    wire::flatten_state(a.states[t], fa);
    wire::flatten_state(b.states[t], fb);
    for (int k = 0; k < wire::kStateWidth; ++k) EXPECT_EQ(fa[k], fb[k]);
  }
  EXPECT_EQ(a.actions, b.actions);
  EXPECT_EQ(a.rewards, b.rewards);
  EXPECT_EQ(a.outcome, b.outcome);
  EXPECT_EQ(a.total_return, b.total_return);
}

TEST(Store, EpisodesComeBackBitForBitAfterReopening) {
  TempDir d;
  const auto eps = some_episodes();
  const std::string db = (d.path / "samples.sqlite").string();
  {
    auto s = open_with_x(db);
    ASSERT_TRUE(s) << s.error();
    ASSERT_TRUE(s.value()->begin());
    for (std::size_t i = 0; i < eps.size(); ++i) ASSERT_TRUE(add(*s.value(), eps[i], i).value());
    // A duplicate inside the transaction and one outside it (autocommit) are refused.
    EXPECT_FALSE(add(*s.value(), eps[1], 1).value());
    ASSERT_TRUE(s.value()->commit());
    EXPECT_FALSE(add(*s.value(), eps[2], 2).value());
  }
  auto s = Store::open(db);
  ASSERT_TRUE(s) << s.error();
  EXPECT_EQ(s.value()->dropped_at_open(), 0u);
  auto back = s.value()->episodes(id("x"), 0, 10);
  ASSERT_TRUE(back) << back.error();
  ASSERT_EQ(back.value().size(), eps.size());
  for (std::size_t i = 0; i < eps.size(); ++i) {
    EXPECT_EQ(back.value()[i].index, i);
    expect_same(back.value()[i].episode, eps[i]);
  }
  // Only the accepted episodes' bytes were written (the duplicates kept none).
  std::uintmax_t expected = 0;
  for (const auto& e : eps)
    expected += e.states.size() * wire::kStateWidth * sizeof(double) + e.actions.size() +
                e.rewards.size() * sizeof(double);
  EXPECT_EQ(fs::file_size(db + "-payload"), expected);
}

TEST(Store, AnAutocommitEpisodeIsStoredAtOnce) {
  TempDir d;
  const auto eps = some_episodes();
  const std::string db = (d.path / "samples.sqlite").string();
  {
    auto s = open_with_x(db);
    ASSERT_TRUE(s) << s.error();
    ASSERT_TRUE(add(*s.value(), eps[0], 7).value());
  }
  auto s = Store::open(db);
  auto back = s.value()->episodes(id("x"), 7, 1);
  ASSERT_TRUE(back);
  ASSERT_EQ(back.value().size(), 1u);
  expect_same(back.value()[0].episode, eps[0]);
}

TEST(Store, InPlaceEpisodesAreWrittenBeforeTheirMessageIsReused) {
  TempDir d;
  const auto eps = some_episodes();
  const std::string db = (d.path / "samples.sqlite").string();
  {
    auto s = open_with_x(db);
    ASSERT_TRUE(s) << s.error();
    ASSERT_TRUE(s.value()->begin());
    // One message for all, refilled after each write_payload (as the learner recycles its
    // inbox), and a duplicate in between that must leave nothing behind.
    wire::EpisodeMessage m;
    for (std::size_t i = 0; i < eps.size(); ++i) {
      encode_episode({"x", i, "w", 0}, eps[i], m);
      ASSERT_TRUE(s.value()->add_episode_in_place(wire::view_of(m)).value());
      if (i == 1) {
        EXPECT_FALSE(s.value()->add_episode_in_place(wire::view_of(m)).value());
      }
      ASSERT_TRUE(s.value()->write_payload());
    }
    encode_episode({"x", 99, "w", 0}, eps[0], m);
    ASSERT_TRUE(s.value()->add_episode_in_place(wire::view_of(m)).value());
    ASSERT_TRUE(s.value()->commit());  // writes what write_payload has not
  }
  auto s = Store::open(db);
  ASSERT_TRUE(s) << s.error();
  auto back = s.value()->episodes(id("x"), 0, 100);
  ASSERT_TRUE(back) << back.error();
  ASSERT_EQ(back.value().size(), eps.size() + 1);
  for (std::size_t i = 0; i < eps.size(); ++i) expect_same(back.value()[i].episode, eps[i]);
  EXPECT_EQ(back.value().back().index, 99u);
  expect_same(back.value().back().episode, eps[0]);
}

TEST(Store, RowsWhosePayloadIsMissingAreDroppedAtOpen) {
  TempDir d;
  const auto eps = some_episodes();
  const std::string db = (d.path / "samples.sqlite").string();
  {
    auto s = open_with_x(db);
    ASSERT_TRUE(s.value()->begin());
    for (std::size_t i = 0; i < eps.size(); ++i) ASSERT_TRUE(add(*s.value(), eps[i], i).value());
    ASSERT_TRUE(s.value()->commit());
  }
  // What a power loss could leave: committed rows, but the payload file cut short inside the
  // last episode.
  fs::resize_file(db + "-payload", fs::file_size(db + "-payload") - 8);
  auto s = Store::open(db);
  ASSERT_TRUE(s) << s.error();
  EXPECT_EQ(s.value()->dropped_at_open(), 1u);
  auto back = s.value()->episodes(id("x"), 0, 10);
  ASSERT_TRUE(back) << back.error();
  ASSERT_EQ(back.value().size(), eps.size() - 1);
  for (std::size_t i = 0; i + 1 < eps.size(); ++i) expect_same(back.value()[i].episode, eps[i]);
}

TEST(Store, AStoreOfAnOlderSchemaIsRefusedWithAClearError) {
  TempDir d;
  const std::string db = (d.path / "samples.sqlite").string();
  {
    sqlite3* raw = nullptr;
    ASSERT_EQ(sqlite3_open(db.c_str(), &raw), SQLITE_OK);
    sqlite3_exec(raw, "PRAGMA user_version=1;", nullptr, nullptr, nullptr);
    sqlite3_close(raw);
  }
  auto s = Store::open(db);
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().find("older learner"), std::string::npos) << s.error();
}

TEST(Store, EpisodesOfAnUnknownExperimentOrBeyondTheKeyRangeAreErrorsNotRows) {
  TempDir d;
  const auto eps = some_episodes();
  const std::string db = (d.path / "samples.sqlite").string();
  auto s = open_with_x(db);
  ASSERT_TRUE(s) << s.error();
  wire::EpisodeMessage m;
  encode_episode({"y", 0, "w", 0}, eps[0], m);
  auto unknown = s.value()->add_episode(wire::view_of(m));
  ASSERT_FALSE(unknown);
  EXPECT_NE(unknown.error().find("no experiment 'y'"), std::string::npos) << unknown.error();
  encode_episode({"x", std::uint64_t{1} << 40, "w", 0}, eps[0], m);
  EXPECT_FALSE(s.value()->add_episode(wire::view_of(m)));
  // The largest index fits, and does not spill into the next experiment's keys.
  ASSERT_TRUE(s.value()->add_experiment(experiment("z")).value());
  encode_episode({"x", (std::uint64_t{1} << 40) - 1, "w", 0}, eps[0], m);
  ASSERT_TRUE(s.value()->add_episode(wire::view_of(m)).value());
  EXPECT_TRUE(s.value()->episodes(id("z"), 0, 100).value().empty());
  ASSERT_EQ(s.value()->episodes(id("x"), 0, std::uint64_t{1} << 41).value().size(), 1u);
  EXPECT_TRUE(s.value()->episodes(id("y"), 0, 10).value().empty());
  EXPECT_EQ(fs::file_size(db + "-payload"), eps[0].states.size() * wire::kStateWidth * 8 +
                                                eps[0].actions.size() + eps[0].rewards.size() * 8);
}

TEST(Store, TheEpisodesViewShowsRowsByExperimentIdAndIndex) {
  TempDir d;
  const auto eps = some_episodes();
  const std::string db = (d.path / "samples.sqlite").string();
  {
    auto s = Store::open(db);
    ASSERT_TRUE(s) << s.error();
    ASSERT_TRUE(s.value()->add_experiment(experiment("first")).value());
    ASSERT_TRUE(s.value()->add_experiment(experiment("second")).value());
    wire::EpisodeMessage m;
    encode_episode({"second", 5, "w2", 3}, eps[0], m);
    ASSERT_TRUE(s.value()->add_episode(wire::view_of(m)).value());
    encode_episode({"first", 6, "w1", 0}, eps[1], m);
    ASSERT_TRUE(s.value()->add_episode(wire::view_of(m)).value());
  }
  sqlite3* raw = nullptr;
  ASSERT_EQ(sqlite3_open_v2(db.c_str(), &raw, SQLITE_OPEN_READONLY, nullptr), SQLITE_OK);
  sqlite3_stmt* q = nullptr;
  ASSERT_EQ(sqlite3_prepare_v2(raw,
                               "SELECT experiment_id, episode_index, worker_id, policy_version "
                               "FROM episodes ORDER BY experiment_id;",
                               -1, &q, nullptr),
            SQLITE_OK);
  std::vector<std::string> rows;
  while (sqlite3_step(q) == SQLITE_ROW)
    rows.push_back(std::string(reinterpret_cast<const char*>(sqlite3_column_text(q, 0))) + " " +
                   std::to_string(sqlite3_column_int64(q, 1)) + " " +
                   reinterpret_cast<const char*>(sqlite3_column_text(q, 2)) + " " +
                   std::to_string(sqlite3_column_int64(q, 3)));
  sqlite3_finalize(q);
  sqlite3_close(raw);
  EXPECT_EQ(rows, (std::vector<std::string>{"first 6 w1 0", "second 5 w2 3"}));
}

}  // namespace
}  // namespace activesense::learner

namespace activesense::learner {
namespace {

std::int64_t count_rows(const std::string& db, const char* sql) {
  sqlite3* raw = nullptr;
  if (sqlite3_open_v2(db.c_str(), &raw, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) return -1;
  sqlite3_stmt* q = nullptr;
  std::int64_t n = -1;
  if (sqlite3_prepare_v2(raw, sql, -1, &q, nullptr) == SQLITE_OK && sqlite3_step(q) == SQLITE_ROW)
    n = sqlite3_column_int64(q, 0);
  sqlite3_finalize(q);
  sqlite3_close(raw);
  return n;
}

TEST(Store, ARolledBackTransactionLeavesNeitherRowsNorPayload) {
  TempDir d;
  const auto eps = some_episodes();
  const std::string db = (d.path / "samples.sqlite").string();
  std::uintmax_t committed_bytes = 0;
  {
    auto s = open_with_x(db);
    ASSERT_TRUE(s) << s.error();
    ASSERT_TRUE(add(*s.value(), eps[0], 0).value());  // committed: stays
    committed_bytes = fs::file_size(db + "-payload");
    ASSERT_GT(committed_bytes, 0u);
    ASSERT_TRUE(s.value()->begin());
    ASSERT_TRUE(s.value()->in_transaction());
    wire::EpisodeMessage m;
    encode_episode({"x", 1, "w", 0}, eps[1], m);
    ASSERT_TRUE(s.value()->add_episode_in_place(wire::view_of(m)).value());
    ASSERT_TRUE(s.value()->write_payload());  // its bytes are in the file now
    EXPECT_GT(fs::file_size(db + "-payload"), committed_bytes);
    ASSERT_TRUE(s.value()->add_episode(wire::view_of(m)).value() ==
                false);  // a duplicate, in between
    encode_episode({"x", 2, "w", 0}, eps[2], m);
    ASSERT_TRUE(s.value()->add_episode_in_place(wire::view_of(m)).value());
    ASSERT_TRUE(s.value()->rollback());
    EXPECT_FALSE(s.value()->in_transaction());
    EXPECT_EQ(fs::file_size(db + "-payload"), committed_bytes);
    // The store goes on from there: the next episode's bytes follow the committed ones.
    ASSERT_TRUE(add(*s.value(), eps[3], 3).value());
  }
  EXPECT_EQ(count_rows(db, "SELECT count(*) FROM episode_rows;"), 2);
  auto s = Store::open(db);
  ASSERT_TRUE(s) << s.error();
  EXPECT_EQ(s.value()->dropped_at_open(), 0u);
  auto back = s.value()->episodes(id("x"), 0, 10);
  ASSERT_TRUE(back) << back.error();
  ASSERT_EQ(back.value().size(), 2u);
  EXPECT_EQ(back.value()[0].index, 0u);
  EXPECT_EQ(back.value()[1].index, 3u);
  expect_same(back.value()[0].episode, eps[0]);
  expect_same(back.value()[1].episode, eps[3]);
}

TEST(Store, APayloadWriteOnAFullDiskRollsTheTransactionBack) {
  TempDir d;
  const auto eps = some_episodes();
  const std::string db = (d.path / "samples.sqlite").string();
  // Every write to /dev/full fails with ENOSPC, for root too: a full disk without a tmpfs.
  fs::create_symlink("/dev/full", db + "-payload");
  auto s = open_with_x(db);
  ASSERT_TRUE(s) << s.error();
  ASSERT_TRUE(s.value()->begin());
  wire::EpisodeMessage m;
  encode_episode({"x", 0, "w", 0}, eps[0], m);
  ASSERT_TRUE(s.value()->add_episode_in_place(wire::view_of(m)).value());
  const Status committed = s.value()->commit();
  ASSERT_FALSE(committed);
  EXPECT_EQ(committed.kind(), ErrorKind::kUnavailable);
  EXPECT_NE(committed.error().find("No space left on device"), std::string::npos)
      << committed.error();
  EXPECT_NE(committed.error().find("rolled back"), std::string::npos) << committed.error();
  EXPECT_FALSE(s.value()->in_transaction());
  // An autocommitted episode fails the same way, and leaves no row either.
  auto single = add(*s.value(), eps[1], 1);
  ASSERT_FALSE(single);
  EXPECT_NE(single.error().find("No space left on device"), std::string::npos) << single.error();
  EXPECT_TRUE(s.value()->episodes(id("x"), 0, 10).value().empty());
  EXPECT_EQ(count_rows(db, "SELECT count(*) FROM episode_rows;"), 0);
}

TEST(Store, StatesAreStoredByTheirNamesAndAnUnknownOneIsAnError) {
  TempDir d;
  const std::string db = (d.path / "samples.sqlite").string();
  {
    auto s = open_with_x(db);
    ASSERT_TRUE(s) << s.error();
    ASSERT_TRUE(s.value()->add_experiment(experiment("y")).value());
    EXPECT_FALSE(s.value()->add_experiment(experiment("y")).value());  // already there
    ASSERT_TRUE(s.value()->set_state(id("x"), wire::ExperimentState::kSucceeded, ""));
    ASSERT_TRUE(s.value()->set_state(id("y"), wire::ExperimentState::kFailed, "why"));
    auto all = s.value()->experiments();
    ASSERT_TRUE(all) << all.error();
    ASSERT_EQ(all->size(), 2u);
    auto y = s.value()->experiment(id("y"));
    ASSERT_TRUE(y) << y.error();
    ASSERT_TRUE(y->has_value());
    EXPECT_EQ((*y)->state, wire::ExperimentState::kFailed);
    EXPECT_EQ((*y)->error, "why");
    EXPECT_FALSE(s.value()->experiment(id("z")).value().has_value());
  }
  EXPECT_EQ(count_rows(db, "SELECT count(*) FROM experiments WHERE state = 'SUCCEEDED';"), 1);
  EXPECT_EQ(count_rows(db, "SELECT count(*) FROM experiments WHERE state = 'FAILED';"), 1);
  {
    sqlite3* raw = nullptr;
    ASSERT_EQ(sqlite3_open(db.c_str(), &raw), SQLITE_OK);
    sqlite3_exec(raw, "UPDATE experiments SET state = 'done' WHERE id = 'x';", nullptr, nullptr,
                 nullptr);
    sqlite3_close(raw);
  }
  auto s = Store::open(db);
  ASSERT_TRUE(s) << s.error();
  auto all = s.value()->experiments();
  ASSERT_FALSE(all);
  EXPECT_NE(all.error().find("unknown state 'done'"), std::string::npos) << all.error();
}

TEST(Store, AStoreOfSchema3IsRefused) {
  TempDir d;
  const std::string db = (d.path / "samples.sqlite").string();
  {
    sqlite3* raw = nullptr;
    ASSERT_EQ(sqlite3_open(db.c_str(), &raw), SQLITE_OK);
    sqlite3_exec(raw, "PRAGMA user_version=3;", nullptr, nullptr, nullptr);
    sqlite3_close(raw);
  }
  auto s = Store::open(db);
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().find("schema version 3"), std::string::npos) << s.error();
}

TEST(Store, ClaimsReportsAndEvaluationsComeBackAfterReopening) {
  TempDir d;
  const std::string db = (d.path / "samples.sqlite").string();
  {
    auto s = Store::open(db);
    ASSERT_TRUE(s) << s.error();
    StoredExperiment e = experiment("named");
    e.claim = "learner-a";
    e.attempt = 3;
    ASSERT_TRUE(s.value()->add_experiment(e).value());
    ASSERT_TRUE(s.value()->add_batch_report(id("named"), {0, "{\"batch\":0}", "{\"p\":1}", ""}));
    ASSERT_TRUE(s.value()->add_batch_report(id("named"), {1, "{\"batch\":1}", "{\"p\":2}", "{}"}));
    ASSERT_TRUE(s.value()->add_evaluation(id("named"), "{\"evaluation\": []}"));
    ASSERT_TRUE(s.value()->set_claim(id("named"), "learner-a", 4, true));
  }
  auto s = Store::open(db);
  ASSERT_TRUE(s) << s.error();
  auto e = s.value()->experiment(id("named"));
  ASSERT_TRUE(e && e->has_value());
  EXPECT_EQ((*e)->claim, "learner-a");
  EXPECT_EQ((*e)->attempt, 4);
  EXPECT_TRUE((*e)->released);
  EXPECT_EQ(s.value()->report_count(id("named")).value(), 2);
  auto from_one = s.value()->batch_reports(id("named"), 1);
  ASSERT_TRUE(from_one) << from_one.error();
  ASSERT_EQ(from_one->size(), 1u);
  EXPECT_EQ(from_one->front().batch, 1);
  EXPECT_EQ(from_one->front().policy_json, "{\"p\":2}");
  EXPECT_EQ(from_one->front().warm_start_json, "{}");
  auto ev = s.value()->evaluation(id("named"));
  ASSERT_TRUE(ev && ev->has_value());
  EXPECT_EQ(**ev, "{\"evaluation\": []}");
  EXPECT_FALSE(s.value()->evaluation(id("other")).value().has_value());
  // A claim the learner could not have written is an error, never a guess.
  {
    sqlite3* raw = nullptr;
    ASSERT_EQ(sqlite3_open(db.c_str(), &raw), SQLITE_OK);
    sqlite3_exec(raw, "UPDATE experiments SET claim = '../x' WHERE id = 'named';", nullptr, nullptr,
                 nullptr);
    sqlite3_close(raw);
  }
  auto bad = s.value()->experiment(id("named"));
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().find("impossible claim '../x'"), std::string::npos) << bad.error();
}

TEST(Store, ASchema4StoreIsMigratedWithItsRowsKept) {
  TempDir d;
  const std::string db = (d.path / "samples.sqlite").string();
  {
    // The tables as schema 4 made them, with one experiment and one report.
    sqlite3* raw = nullptr;
    ASSERT_EQ(sqlite3_open(db.c_str(), &raw), SQLITE_OK);
    const char* v4 = R"(
      CREATE TABLE experiments (
        number INTEGER PRIMARY KEY, id TEXT NOT NULL UNIQUE,
        config_json TEXT NOT NULL, warm_start_json TEXT NOT NULL,
        state TEXT NOT NULL, error TEXT NOT NULL DEFAULT '', rejected INTEGER NOT NULL DEFAULT 0,
        created_at TEXT NOT NULL DEFAULT (datetime('now')));
      CREATE TABLE episode_rows (
        key INTEGER PRIMARY KEY, policy_version INTEGER NOT NULL,
        worker_id TEXT NOT NULL, seed INTEGER NOT NULL, outcome INTEGER NOT NULL,
        miss_distance_cm REAL, total_return REAL NOT NULL, duration_s REAL NOT NULL,
        payload_offset INTEGER NOT NULL, states_bytes INTEGER NOT NULL,
        actions_bytes INTEGER NOT NULL, rewards_bytes INTEGER NOT NULL);
      CREATE TABLE batches (
        experiment_id TEXT NOT NULL, batch INTEGER NOT NULL, report_json TEXT NOT NULL,
        PRIMARY KEY (experiment_id, batch));
      INSERT INTO experiments (id, config_json, warm_start_json, state, rejected)
        VALUES ('old', '{}', '', 'SUCCEEDED', 2);
      INSERT INTO batches VALUES ('old', 0, '{"batch": 0}');
      PRAGMA user_version=4;)";
    ASSERT_EQ(sqlite3_exec(raw, v4, nullptr, nullptr, nullptr), SQLITE_OK);
    sqlite3_close(raw);
  }
  {
    auto s = Store::open(db);
    ASSERT_TRUE(s) << s.error();
    auto e = s.value()->experiment(id("old"));
    ASSERT_TRUE(e && e->has_value()) << (e ? "" : e.error());
    EXPECT_EQ((*e)->state, wire::ExperimentState::kSucceeded);
    EXPECT_EQ((*e)->rejected, 2u);
    EXPECT_EQ((*e)->claim, "*");  // the direct mode it came through
    EXPECT_EQ((*e)->attempt, 1);
    EXPECT_FALSE((*e)->released);
    auto reports = s.value()->batch_reports(id("old"), 0);
    ASSERT_TRUE(reports) << reports.error();
    ASSERT_EQ(reports->size(), 1u);
    EXPECT_EQ(reports->front().report_json, "{\"batch\": 0}");
    EXPECT_EQ(reports->front().policy_json, "");  // never republished
    ASSERT_TRUE(s.value()->add_evaluation(id("old"), "{}"));
  }
  EXPECT_EQ(count_rows(db, "PRAGMA user_version;"), 5);
  // Opened again it is simply a schema-5 store.
  auto again = Store::open(db);
  ASSERT_TRUE(again) << again.error();
  EXPECT_TRUE(again.value()->evaluation(id("old")).value().has_value());
}

}  // namespace
}  // namespace activesense::learner
