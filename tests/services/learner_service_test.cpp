// The learner as a process on loopback DDS (domains 130-135, used by no other test) against what
// a submitter can send: a warm start over DDS starts from those weights (as `activesense train
// --warm-start` does); a bad configuration over DDS ends FAILED with the field named; hostile ids
// are refused and never become paths; a conflicting re-submission is refused while the first
// experiment runs on untouched; a full disk (the payload file is /dev/full, which fails every
// write for root too) is retried and then fails the experiment with the reason; bad experiment
// files stop the learner with exit 2 naming the field, before anything is created.
#include <sqlite3.h>

#include "service_harness.hpp"

namespace activesense {
namespace {

using namespace service_test;

// A learner that stays up (no --exit-when-done): several submissions can reach it.
std::unique_ptr<Process> serving_learner(const Fixture& f, const std::string& state,
                                         std::vector<std::string> extra = {}) {
  std::vector<std::string> args = {"--domain",           f.domain, "--state-dir", f.path(state),
                                   "--worker-timeout-s", "1.5"};
  args.insert(args.end(), extra.begin(), extra.end());
  return std::make_unique<Process>(ACTIVESENSE_LEARNER, args, f.path("learner.log"));
}

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  return std::string((std::istreambuf_iterator<char>(in)), {});
}

// One column of the learner's experiments table for an id ("" when there is no such row).
std::string stored_column(const std::string& db_path, const std::string& id, const char* column) {
  std::string out;
  sqlite3* db = nullptr;
  if (sqlite3_open_v2(db_path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) return out;
  sqlite3_stmt* s = nullptr;
  const std::string sql = std::string("SELECT ") + column + " FROM experiments WHERE id = ?;";
  sqlite3_prepare_v2(db, sql.c_str(), -1, &s, nullptr);
  sqlite3_bind_text(s, 1, id.c_str(), -1, SQLITE_TRANSIENT);
  if (sqlite3_step(s) == SQLITE_ROW && sqlite3_column_text(s, 0))
    out = reinterpret_cast<const char*>(sqlite3_column_text(s, 0));
  sqlite3_finalize(s);
  sqlite3_close(db);
  return out;
}

long count_experiments(const std::string& db_path) {
  long n = -1;
  sqlite3* db = nullptr;
  if (sqlite3_open_v2(db_path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) return n;
  sqlite3_stmt* s = nullptr;
  sqlite3_prepare_v2(db, "SELECT count(*) FROM experiments;", -1, &s, nullptr);
  if (sqlite3_step(s) == SQLITE_ROW) n = sqlite3_column_int64(s, 0);
  sqlite3_finalize(s);
  sqlite3_close(db);
  return n;
}

std::size_t occurrences(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (auto at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

TEST(LearnerService, AWarmStartOverDdsStartsFromThoseWeightsAsTrainDoes) {
  Fixture f("warm", 130);
  const std::string first = f.write("first.json", R"({"evaluation": {"enabled": false},
        "name": "first", "seed": 11, "training": {"episodes_per_batch": 6,
                        "max_batches": 2, "max_iterations": 6}})");
  const std::string second_text = R"({"evaluation": {"enabled": false},
        "name": "second", "seed": 12, "training":
      {"episodes_per_batch": 6, "max_batches": 2, "max_iterations": 6}})";
  const std::string second = f.write("second.json", second_text);
  Process prior(ACTIVESENSE_CLI, {"train", "--out", f.path("prior"), "--config", first},
                f.path("train.log"));
  ASSERT_EQ(prior.wait(120), 0) << f.log("train.log");
  const std::string warm = read_text(f.path("prior/warm_start.json"));
  ASSERT_FALSE(warm.empty());
  Process warmed(ACTIVESENSE_CLI,
                 {"train", "--out", f.path("warmed"), "--config", second, "--warm-start",
                  f.path("prior/warm_start.json")},
                 f.path("train.log"));
  ASSERT_EQ(warmed.wait(120), 0) << f.log("train.log");
  const auto expected = weights_of(f.path("warmed/policy.json"));
  ASSERT_EQ(expected.size(), 324u);
  const auto cold = train_weights(f, second);
  ASSERT_NE(expected, cold) << "the warm start must make a difference for this test to mean it";

  auto learner = f.learner("", "state");  // exits once the submitted experiment has ended
  auto worker = f.worker("w");
  Submitter submitter(130);
  ASSERT_TRUE(submitter.submit("second", second_text, warm));
  ASSERT_EQ(learner->wait(120), 0) << f.log("learner.log");
  EXPECT_EQ(status_of(f, "state", "second")["state"], "SUCCEEDED");
  EXPECT_EQ(weights_of(f.path("state/experiments/second/policy.json")), expected);
  EXPECT_EQ(stored_column(f.path("state/samples.sqlite"), "second", "warm_start_json"), warm);
}

TEST(LearnerService, ABadConfigurationOverDdsEndsFailedWithTheFieldNamed) {
  Fixture f("badconfig", 131);
  auto learner = serving_learner(f, "state");
  Submitter submitter(131);
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"zero", R"({"name": "zero", "training": {"episodes_per_batch": 0}})"},
      {"typed", R"({"name": "typed", "seed": "four"})"},
      {"unknown", R"({"name": "unknown", "colour": "red"})"},
      {"notjson", R"({"name": )"},
  };
  const std::vector<std::string> field = {"episodes_per_batch", "seed", "colour", "JSON"};
  for (const auto& [id, config] : bad) ASSERT_TRUE(submitter.submit(id, config));
  for (std::size_t i = 0; i < bad.size(); ++i) {
    const std::string& id = bad[i].first;
    EXPECT_TRUE(submitter.wait_status(id,
                                      [&](const Submitter::Seen& s) {
                                        return s.state == "FAILED" &&
                                               s.error.find(field[i]) != std::string::npos;
                                      }))
        << id << ": " << submitter.last().count(id) << "\n"
        << f.log("learner.log");
    ASSERT_TRUE(wait_status(f, "state", id, [](const nlohmann::json& s) {
      return s["state"] == "FAILED";
    })) << f.log("learner.log");
    EXPECT_NE(status_of(f, "state", id)["error"].get<std::string>().find(field[i]),
              std::string::npos)
        << status_of(f, "state", id).dump();
    EXPECT_EQ(stored_column(f.path("state/samples.sqlite"), id, "state"), "FAILED");
    EXPECT_NE(stored_column(f.path("state/samples.sqlite"), id, "error").find(field[i]),
              std::string::npos);
  }
  learner->terminate();
  EXPECT_EQ(learner->wait(20), 0) << f.log("learner.log");
}

TEST(LearnerService, HostileIdsAreRefusedAndNeverBecomePaths) {
  Fixture f("hostile", 132);
  const std::string outside = "as-hostile-" + std::to_string(getpid());
  const std::vector<std::string> hostile = {
      "../../" + outside, "/tmp/" + outside,    "",          "a/b",   "..",
      ".hidden",          std::string(65, 'x'), "new\nline", "sp ace"};
  auto learner = serving_learner(f, "state");
  Submitter submitter(132);
  const std::string config = R"({"seed": 1, "training": {"episodes_per_batch": 2}})";
  for (const auto& id : hostile) {
    ASSERT_TRUE(submitter.submit(id, config));
    EXPECT_TRUE(submitter.wait_status(
        id,
        [](const Submitter::Seen& s) {
          return s.state == "FAILED" && s.error.find("invalid argument") != std::string::npos;
        }))
        << "'" << id << "'\n"
        << f.log("learner.log");
  }
  learner->terminate();
  EXPECT_EQ(learner->wait(20), 0) << f.log("learner.log");
  EXPECT_EQ(occurrences(f.log("learner.log"), "refused a submission"), hostile.size())
      << f.log("learner.log");
  EXPECT_FALSE(fs::exists(f.dir.parent_path() / outside));
  EXPECT_FALSE(fs::exists(fs::path(testing::TempDir()) / outside));
  EXPECT_FALSE(fs::exists("/tmp/" + outside));
  EXPECT_FALSE(fs::exists(f.path("state/experiments")) &&
               !fs::is_empty(f.path("state/experiments")));
  EXPECT_EQ(count_experiments(f.path("state/samples.sqlite")), 0);
}

TEST(LearnerService, AConflictingResubmissionIsRefusedAndTheFirstExperimentRunsOnUntouched) {
  Fixture f("conflict", 133);
  const std::string text = R"({"evaluation": {"enabled": false},
        "name": "cf", "seed": 9, "training": {"episodes_per_batch": 8,
                               "max_batches": 3, "max_iterations": 6}})";
  const std::string config = f.write("cf.json", text);
  const auto expected = train_weights(f, config);
  auto learner = serving_learner(f, "state", {"--experiment", config});
  Submitter submitter(133);
  // The same experiment again, differently spaced: idempotent.
  ASSERT_TRUE(submitter.submit("cf", R"({"evaluation": {"enabled": false},
        "training": {"max_iterations": 6, "max_batches": 3,
      "episodes_per_batch": 8}, "seed": 9, "name": "cf"})"));
  // Another configuration, and the same one with a warm start: conflicts.
  ASSERT_TRUE(submitter.submit("cf", R"({"evaluation": {"enabled": false},
        "name": "cf", "seed": 10})"));
  EXPECT_TRUE(submitter.wait_status("cf", [](const Submitter::Seen& s) {
    return s.error.rfind("conflict: ", 0) == 0 && s.state == "RUNNING";
  })) << f.log("learner.log");
  auto worker = f.worker("w");
  ASSERT_TRUE(wait_status(f, "state", "cf", [](const nlohmann::json& s) {
    return s["state"] == "SUCCEEDED";
  })) << f.log("learner.log");
  ASSERT_TRUE(submitter.submit("cf", text, R"({"weights": []})"));
  EXPECT_TRUE(submitter.wait_status("cf", [](const Submitter::Seen& s) {
    return s.error.rfind("conflict: ", 0) == 0 && s.state == "SUCCEEDED";
  })) << f.log("learner.log");
  learner->terminate();
  EXPECT_EQ(learner->wait(20), 0) << f.log("learner.log");
  const std::string log = f.log("learner.log");
  EXPECT_EQ(occurrences(log, "conflict: "), 2u) << log;
  // The first experiment: its configuration, state, episodes and weights are its own.
  EXPECT_EQ(
      nlohmann::json::parse(stored_column(f.path("state/samples.sqlite"), "cf", "config_json")),
      nlohmann::json::parse(text));
  EXPECT_EQ(stored_column(f.path("state/samples.sqlite"), "cf", "state"), "SUCCEEDED");
  EXPECT_EQ(stored_column(f.path("state/samples.sqlite"), "cf", "warm_start_json"), "");
  EXPECT_EQ(status_of(f, "state", "cf")["error"], "");
  expect_every_index_once(stored_episodes(f.path("state/samples.sqlite"), "cf"), 24);
  EXPECT_EQ(weights_of(f.path("state/experiments/cf/policy.json")), expected);
}

TEST(LearnerService, AFullDiskIsRetriedThenFailsTheExperimentWithTheReason) {
  Fixture f("fulldisk", 134);
  const std::string config = f.write("c.json", R"({"evaluation": {"enabled": false},
        "name": "full", "seed": 3, "training": {"episodes_per_batch": 6,
                             "max_batches": 2}})");
  fs::create_directories(f.path("state"));
  fs::create_symlink("/dev/full", f.path("state/samples.sqlite-payload"));
  auto learner = f.learner(config, "state", {"--episodes-per-order", "1"});
  auto worker = f.worker("w");
  ASSERT_EQ(learner->wait(120), 0) << f.log("learner.log");
  const auto status = status_of(f, "state", "full");
  EXPECT_EQ(status["state"], "FAILED");
  const std::string error = status["error"];
  EXPECT_NE(error.find("No space left on device"), std::string::npos) << error;
  EXPECT_NE(error.find("5 times in a row"), std::string::npos) << error;
  EXPECT_EQ(stored_column(f.path("state/samples.sqlite"), "full", "state"), "FAILED");
  EXPECT_EQ(stored_column(f.path("state/samples.sqlite"), "full", "error"), error);
  const std::string log = f.log("learner.log");
  for (int k = 1; k < 5; ++k)
    EXPECT_NE(log.find("store failure " + std::to_string(k) + " of 5"), std::string::npos) << log;
  EXPECT_TRUE(stored_episodes(f.path("state/samples.sqlite"), "full").empty());
  EXPECT_EQ(status["episodes_stored"], 0);
}

TEST(LearnerService, SubmitDdsWaitEndsWithExitOneWhenItsSubmissionIsAConflict) {
  Fixture f("conflictcli", 146);
  // Known to the learner and RUNNING (no workers yet): a re-submission with another configuration
  // is refused, and that `submit-dds --wait` must say so instead of following the first
  // experiment; the refusal, published on the id's status, must not end the wait of the first
  // experiment's own submitter.
  const std::string config = f.write("cc.json",
                                     R"({"evaluation": {"enabled": false},
        "name": "cc", "seed": 9, "training": {"episodes_per_batch": 8, "max_batches": 2,
          "max_iterations": 6}})");
  auto learner = serving_learner(f, "state");
  Process first(ACTIVESENSE_CLI,
                {"submit-dds", config, "--domain", f.domain, "--wait", "--status-timeout", "60"},
                f.path("first.log"));
  ASSERT_TRUE(wait_status(f, "state", "cc", [](const nlohmann::json& s) {
    return s["state"] == "RUNNING";
  })) << f.log("learner.log");
  const std::string other = f.write("other.json", R"({"evaluation": {"enabled": false},
        "name": "cc", "seed": 10})");
  Process submit(ACTIVESENSE_CLI,
                 {"submit-dds", other, "--domain", f.domain, "--wait", "--status-timeout", "30"},
                 f.path("submit.log"));
  EXPECT_EQ(submit.wait(60), 1) << f.log("submit.log") << f.log("learner.log");
  EXPECT_NE(f.log("submit.log").find("was refused: conflict: "), std::string::npos)
      << f.log("submit.log");
  auto worker = f.worker("w");
  EXPECT_EQ(first.wait(120), 0) << f.log("first.log") << f.log("learner.log");
  EXPECT_NE(f.log("first.log").find("experiment cc: SUCCEEDED"), std::string::npos)
      << f.log("first.log");
  learner->terminate();
  EXPECT_EQ(learner->wait(20), 0) << f.log("learner.log");
}

TEST(LearnerService, AResumedExperimentWhoseLastBatchWasLearnedEndsWithoutAnotherBatch) {
  Fixture f("lastbatch", 147);
  const std::string config = f.write("lb.json", R"({"evaluation": {"enabled": false},
        "name": "lb", "seed": 4, "training": {"episodes_per_batch": 6,
                     "max_batches": 2, "max_iterations": 6}})");
  {
    auto learner = f.learner(config, "state");
    auto worker = f.worker("w");
    ASSERT_EQ(learner->wait(120), 0) << f.log("learner.log");
  }
  const std::string db = f.path("state/samples.sqlite");
  const auto weights = weights_of(f.path("state/experiments/lb/policy.json"));
  // As if killed after learning the last batch but before recording the end.
  {
    sqlite3* h = nullptr;
    ASSERT_EQ(sqlite3_open(db.c_str(), &h), SQLITE_OK);
    ASSERT_EQ(sqlite3_exec(h, "UPDATE experiments SET state = 'RUNNING' WHERE id = 'lb';", nullptr,
                           nullptr, nullptr),
              SQLITE_OK);
    sqlite3_close(h);
  }
  fs::remove(f.path("state/experiments/lb/policy.json"));
  auto again = f.learner("", "state");  // no workers: it must not need any
  ASSERT_EQ(again->wait(60), 0) << f.log("learner.log");
  EXPECT_EQ(stored_column(db, "lb", "state"), "SUCCEEDED");
  EXPECT_EQ(weights_of(f.path("state/experiments/lb/policy.json")), weights);
  EXPECT_EQ(status_of(f, "state", "lb")["batches_done"], 2) << f.log("learner.log");
  expect_every_index_once(stored_episodes(db, "lb"), 12);
}

TEST(LearnerService, BadExperimentFilesExitTwoNamingTheFieldBeforeAnythingIsCreated) {
  Fixture f("badfiles", 135);
  // /tmp is shared with other users' runs: only a file this test could have made counts.
  const bool beside_existed = fs::exists(f.dir.parent_path() / "x");
  const std::vector<std::pair<std::string, std::string>> files = {
      {R"({"name": 5})", "name must be a string"},
      {R"({"name": "../../x"})", "name (the experiment id)"},
      {R"({"name": "/abs"})", "name (the experiment id)"},
      {R"({"name": "ok", "training": {"episodes_per_batch": 0}})", "episodes_per_batch"},
      {R"({"name": "ok", "seed": -1})", "seed"},
      {R"({"name": "ok", "training": {"episodes_per_batch": 1e300}})", "episodes_per_batch"},
      {"{", "is not valid JSON"},
      {"[]", "not a JSON object"},
  };
  for (std::size_t i = 0; i < files.size(); ++i) {
    const std::string file =
        f.write(numbered("bad", static_cast<int>(i)) + ".json", files[i].first);
    const std::string log = numbered("bad", static_cast<int>(i)) + ".log";
    Process p(ACTIVESENSE_LEARNER,
              {"--domain", f.domain, "--state-dir", f.path("state"), "--experiment", file},
              f.path(log));
    EXPECT_EQ(p.wait(20), 2) << files[i].first << "\n" << f.log(log);
    EXPECT_NE(f.log(log).find(files[i].second), std::string::npos) << files[i].first << "\n"
                                                                   << f.log(log);
    EXPECT_EQ(f.log(log).find("terminate"), std::string::npos) << f.log(log);
  }
  Process missing(ACTIVESENSE_LEARNER,
                  {"--domain", f.domain, "--state-dir", f.path("state"), "--experiment",
                   f.path("missing.json")},
                  f.path("missing.log"));
  EXPECT_EQ(missing.wait(20), 2);
  EXPECT_NE(f.log("missing.log").find("cannot open"), std::string::npos) << f.log("missing.log");
  // A device that never ends is read only up to the JSON file cap.
  Process endless(
      ACTIVESENSE_LEARNER,
      {"--domain", f.domain, "--state-dir", f.path("state"), "--experiment", "/dev/zero"},
      f.path("endless.log"));
  EXPECT_EQ(endless.wait(60), 2);
  EXPECT_NE(f.log("endless.log").find("larger than"), std::string::npos) << f.log("endless.log");
  EXPECT_FALSE(fs::exists(f.path("state")));
  EXPECT_FALSE(fs::exists(f.dir / "x"));
  if (!beside_existed) {
    EXPECT_FALSE(fs::exists(f.dir.parent_path() / "x"));
  }
}

}  // namespace
}  // namespace activesense
