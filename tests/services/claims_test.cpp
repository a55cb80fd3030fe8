// Claims and acknowledgements through real processes on loopback DDS (domains 165-168): a learner
// runs only what names it (a second learner leaves it alone, an unassigned experiment runs
// nowhere); reassigned to another learner and attempt, the first learner lets it go silently and
// the second ends it; STOPPED ends it STOPPED with no more orders; reports are republished until
// an Ack covers them, also by a restarted learner from its store, and --exit-when-done waits for
// that acknowledgement (a malformed Ack is ignored); a report lost to a kill between learning and
// storing it is stored at the restart; bad --id and --republish-interval-s values exit 2; an
// evaluation is republished until acknowledged.
#include <sqlite3.h>

#include "service_harness.hpp"
#include "support/eventually.hpp"
#include "wire/messages.hpp"

namespace activesense {
namespace {

using namespace service_test;

std::string config_of(const std::string& name, int max_batches = 2) {
  return R"({"name": ")" + name + R"(", "seed": 7, "training": {"episodes_per_batch": 4,
      "max_batches": )" +
         std::to_string(max_batches) +
         R"(, "max_iterations": 4}, "evaluation": {"enabled": false}})";
}

std::unique_ptr<Process> learner_named(const Fixture& f, const std::string& id,
                                       std::vector<std::string> extra = {}) {
  std::vector<std::string> args = {
      "--domain", f.domain, "--state-dir",        f.path(id + "-state"),
      "--id",     id,       "--worker-timeout-s", "1.5"};
  args.insert(args.end(), extra.begin(), extra.end());
  return std::make_unique<Process>(ACTIVESENSE_LEARNER, args, f.path(id + ".log"));
}

// A query on a learner's store with one integer answer (-1 when there is none).
long long store_value(const Fixture& f, const std::string& learner, const std::string& sql) {
  long long n = -1;
  sqlite3* db = nullptr;
  const std::string path = f.path(learner + "-state/samples.sqlite");
  if (sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr) == SQLITE_OK) {
    sqlite3_stmt* s = nullptr;
    sqlite3_prepare_v2(db, sql.c_str(), -1, &s, nullptr);
    if (sqlite3_step(s) == SQLITE_ROW) n = sqlite3_column_int64(s, 0);
    sqlite3_finalize(s);
  }
  sqlite3_close(db);
  return n;
}

long long stored_episodes_of(const Fixture& f, const std::string& learner, const std::string& id) {
  return store_value(f, learner,
                     "SELECT count(*) FROM episodes WHERE experiment_id = '" + id + "';");
}

constexpr testing_support::Eventually eventually{60, std::chrono::milliseconds(20)};

TEST(Claims, ALearnerRunsOnlyWhatNamesIt) {
  Fixture f("claims-own", 165);
  auto a = learner_named(f, "learner-a");
  auto b = learner_named(f, "learner-b");
  auto w = f.worker("w1");
  Submitter submitter(165);
  // Unassigned: no learner runs it.
  ASSERT_TRUE(submitter.submit("nobody", config_of("nobody"), "", "", 1));
  ASSERT_TRUE(submitter.submit("for-a", config_of("for-a"), "", "learner-a", 1));
  ASSERT_TRUE(submitter.wait_status(
      "for-a", [](const Submitter::Seen& s) { return s.state == "SUCCEEDED"; }, 120))
      << f.log("learner-a.log");
  for (const auto& [id, seen] : submitter.history()) {
    EXPECT_EQ(id, "for-a");  // nothing about the unassigned one
    EXPECT_EQ(seen.learner_id, "learner-a");
    EXPECT_EQ(seen.attempt, 1);
  }
  EXPECT_EQ(submitter.last().at("for-a").phase, "done");
  EXPECT_EQ(stored_episodes_of(f, "learner-a", "for-a"), 8);
  // learner-b stored neither, learner-a not the unassigned one.
  EXPECT_EQ(store_value(f, "learner-b", "SELECT count(*) FROM experiments;"), 0)
      << f.log("learner-b.log");
  EXPECT_EQ(store_value(f, "learner-a", "SELECT count(*) FROM experiments WHERE id = 'nobody';"),
            0);
  EXPECT_EQ(f.log("learner-b.log").find("accepted"), std::string::npos) << f.log("learner-b.log");
}

TEST(Claims, AReassignedExperimentIsLetGoAndTheNewLearnerEndsIt) {
  Fixture f("claims-move", 166);
  auto a = learner_named(f, "learner-a");
  auto b = learner_named(f, "learner-b");
  Submitter submitter(166);
  const std::string config = config_of("moved", 3);
  // No worker yet: learner-a holds it RUNNING without progress.
  ASSERT_TRUE(submitter.submit("moved", config, "", "learner-a", 1));
  ASSERT_TRUE(submitter.wait_status("moved", [](const Submitter::Seen& s) {
    return s.state == "RUNNING" && s.learner_id == "learner-a";
  })) << f.log("learner-a.log");
  ASSERT_TRUE(submitter.submit("moved", config, "", "learner-b", 2));
  ASSERT_TRUE(eventually([&] {
    return f.log("learner-a.log").find("experiment 'moved' (attempt 1) is released") !=
           std::string::npos;
  })) << f.log("learner-a.log");
  auto w = f.worker("w1");
  ASSERT_TRUE(submitter.wait_status(
      "moved", [](const Submitter::Seen& s) { return s.state == "SUCCEEDED"; }, 120))
      << f.log("learner-b.log");
  bool b_seen = false;
  for (const auto& [id, seen] : submitter.history()) {
    if (seen.learner_id == "learner-a") {
      EXPECT_FALSE(b_seen) << "learner-a spoke after learner-b took over";
      EXPECT_EQ(seen.state, "RUNNING");
      EXPECT_EQ(seen.attempt, 1);
    } else {
      b_seen = true;
      EXPECT_EQ(seen.learner_id, "learner-b");
      EXPECT_EQ(seen.attempt, 2);
    }
  }
  EXPECT_TRUE(b_seen);
  EXPECT_EQ(stored_episodes_of(f, "learner-b", "moved"), 12);
  EXPECT_EQ(stored_episodes_of(f, "learner-a", "moved"), 0);
  EXPECT_EQ(store_value(f, "learner-a", "SELECT released FROM experiments WHERE id = 'moved';"), 1);
  // A stale sample (attempt 1 naming learner-a again) does not bring it back.
  ASSERT_TRUE(submitter.submit("moved", config, "", "learner-a", 1));
  ASSERT_TRUE(submitter.submit("later", config_of("later", 1), "", "learner-a", 1));
  ASSERT_TRUE(submitter.wait_status(
      "later", [](const Submitter::Seen& s) { return s.state == "SUCCEEDED"; }, 120))
      << f.log("learner-a.log");
  EXPECT_EQ(stored_episodes_of(f, "learner-a", "moved"), 0) << f.log("learner-a.log");
  EXPECT_EQ(store_value(f, "learner-a", "SELECT released FROM experiments WHERE id = 'moved';"), 1);
}

TEST(Claims, StoppedEndsTheRunStoppedWithNoMoreOrders) {
  Fixture f("claims-stop", 167);
  auto a = learner_named(f, "learner-a");
  Submitter submitter(167);
  const std::string config = config_of("halt", 3);
  ASSERT_TRUE(submitter.submit("halt", config, "", "learner-a", 1));
  ASSERT_TRUE(submitter.wait_status("halt", [](const Submitter::Seen& s) {
    return s.state == "RUNNING";
  })) << f.log("learner-a.log");
  ASSERT_TRUE(submitter.submit("halt", config, "", "learner-a", 1, "STOPPED"));
  ASSERT_TRUE(submitter.wait_status("halt", [](const Submitter::Seen& s) {
    return s.state == "STOPPED" && s.learner_id == "learner-a" && s.phase == "done";
  })) << f.log("learner-a.log");
  EXPECT_EQ(store_value(f, "learner-a",
                        "SELECT count(*) FROM experiments WHERE id = 'halt' AND state = "
                        "'STOPPED';"),
            1);
  // A worker now gets orders of another experiment only: the stopped one stays as it was.
  auto w = f.worker("w1");
  ASSERT_TRUE(submitter.submit("after", config_of("after", 1), "", "learner-a", 1));
  ASSERT_TRUE(submitter.wait_status(
      "after", [](const Submitter::Seen& s) { return s.state == "SUCCEEDED"; }, 120))
      << f.log("learner-a.log");
  EXPECT_EQ(stored_episodes_of(f, "learner-a", "after"), 4);
  EXPECT_EQ(stored_episodes_of(f, "learner-a", "halt"), 0);
  // RUNNING again under the same attempt does not undo the stop.
  ASSERT_TRUE(submitter.submit("halt", config, "", "learner-a", 1));
  ASSERT_TRUE(submitter.submit("after2", config_of("after2", 1), "", "learner-a", 1));
  ASSERT_TRUE(submitter.wait_status(
      "after2", [](const Submitter::Seen& s) { return s.state == "SUCCEEDED"; }, 120));
  EXPECT_EQ(stored_episodes_of(f, "learner-a", "halt"), 0);
  EXPECT_EQ(submitter.last().at("halt").state, "STOPPED");
}

// The API's side of the acknowledgements: reads batch reports, writes Acks.
struct FakeApi {
  std::unique_ptr<dds::Participant> participant;
  dds::Reader<activesense_msg_BatchReport> reports;
  dds::Writer<activesense_msg_Ack> acks;
  dds::Reader<activesense_msg_Evaluation> evaluations;
  std::map<int, int> copies;  // batch -> valid samples received
  int evaluation_copies = 0;
  std::string last_results;
  std::vector<std::string> refused;
  std::string last_warm_start;

  explicit FakeApi(int domain) {
    dds::DomainOptions o;
    o.domain_id = static_cast<std::uint32_t>(domain);
    auto p = dds::Participant::create(o);
    EXPECT_TRUE(p) << p.error();
    participant = std::move(p.value());
    auto r = dds::open_reader<activesense_msg_BatchReport>(*participant);
    auto w = dds::open_writer<activesense_msg_Ack>(*participant);
    auto e = dds::open_reader<activesense_msg_Evaluation>(*participant);
    EXPECT_TRUE(r && w && e);
    reports = std::move(r.value());
    acks = std::move(w.value());
    evaluations = std::move(e.value());
  }
  void take(const std::string& learner, int attempt) {
    reports.take([&](const activesense_msg_BatchReport& m) {
      auto r = wire::decode_batch_report(m);
      if (!r) return refused.push_back(r.error());
      if (r->learner_id != learner || r->attempt != attempt)
        return refused.push_back("from " + r->learner_id);
      ++copies[r->batch];
      if (!r->warm_start_json.empty()) last_warm_start = r->warm_start_json;
    });
    evaluations.take([&](const activesense_msg_Evaluation& m) {
      auto e = wire::decode_evaluation(m);
      if (!e) return refused.push_back(e.error());
      if (e->learner_id != learner || e->attempt != attempt)
        return refused.push_back("from " + e->learner_id);
      ++evaluation_copies;
      last_results = e->results_json;
    });
  }
  bool ack(const std::string& id, int batches, bool evaluated = false) {
    const wire::Ack a{wire::ExperimentId::parse(id).value(), batches, evaluated};
    return static_cast<bool>(acks.write(wire::to_message(a)));
  }
};

TEST(Claims, ReportsAreRepublishedUntilAcknowledgedAlsoAfterARestart) {
  Fixture f("claims-ack", 168);
  FakeApi api(168);
  const std::vector<std::string> fast = {"--republish-interval-s", "0.2", "--exit-when-done"};
  auto a = learner_named(f, "learner-a", fast);
  auto w = f.worker("w1");
  Submitter submitter(168);
  ASSERT_TRUE(api.ack("rp", 0));  // the API holds nothing yet
  ASSERT_TRUE(submitter.submit("rp", config_of("rp", 2), "", "learner-a", 1));
  ASSERT_TRUE(submitter.wait_status(
      "rp", [](const Submitter::Seen& s) { return s.state == "SUCCEEDED"; }, 120))
      << f.log("learner-a.log");
  // Unacknowledged, both reports come again and again, and the learner does not exit.
  ASSERT_TRUE(eventually([&] {
    api.take("learner-a", 1);
    return api.copies[0] >= 3 && api.copies[1] >= 3;
  })) << f.log("learner-a.log");
  EXPECT_TRUE(api.refused.empty()) << api.refused.front();
  EXPECT_NE(api.last_warm_start.find("\"A_column_major\""), std::string::npos);
  EXPECT_EQ(a->wait(0.5), -1);
  // A malformed Ack is ignored with the reason logged (and acknowledges nothing).
  activesense_msg_Ack bad{};
  const std::string rp = "rp";
  bad.experiment_id = dds::borrow_string(rp);
  bad.batches_stored = -5;
  ASSERT_TRUE(api.acks.write(bad));
  ASSERT_TRUE(eventually([&] {
    return f.log("learner-a.log")
               .find(
                   "ignored an acknowledgement: Ack: batches_stored must be "
                   ">= 0, got -5") != std::string::npos;
  })) << f.log("learner-a.log");
  // Killed before any acknowledgement: restarted, it republishes from its store.
  a->kill9();
  api.copies.clear();
  a = learner_named(f, "learner-a", fast);
  ASSERT_TRUE(eventually([&] {
    api.take("learner-a", 1);
    return api.copies[0] >= 2 && api.copies[1] >= 2;
  })) << f.log("learner-a.log");
  // Batch 0 acknowledged: only batch 1 comes again.
  ASSERT_TRUE(api.ack("rp", 1));
  api.take("learner-a", 1);
  const int batch0 = api.copies[0], batch1 = api.copies[1];
  ASSERT_TRUE(eventually([&] {
    api.take("learner-a", 1);
    return api.copies[1] >= batch1 + 3;
  })) << f.log("learner-a.log");
  EXPECT_LE(api.copies[0], batch0 + 1);  // at most one in flight when the Ack arrived
  // Everything acknowledged: the learner has nothing left to deliver and exits.
  ASSERT_TRUE(api.ack("rp", 2));
  EXPECT_EQ(a->wait(30), 0) << f.log("learner-a.log");
}

TEST(Claims, AReportLostToAKillBetweenLearningAndStoringIsStoredAtTheRestart) {
  Fixture f("claims-lost-report", 169);
  const std::string config = f.write("lost.json", config_of("lost", 2));
  {
    auto learner = f.learner(config, "x-state");
    auto worker = f.worker("w");
    ASSERT_EQ(learner->wait(120), 0) << f.log("learner.log");
  }
  // As if killed after learning the last batch but before storing its report.
  {
    sqlite3* h = nullptr;
    ASSERT_EQ(sqlite3_open(f.path("x-state/samples.sqlite").c_str(), &h), SQLITE_OK);
    ASSERT_EQ(sqlite3_exec(h,
                           "UPDATE experiments SET state = 'RUNNING' WHERE id = 'lost'; DELETE "
                           "FROM batches WHERE experiment_id = 'lost' AND batch = 1;",
                           nullptr, nullptr, nullptr),
              SQLITE_OK);
    sqlite3_close(h);
  }
  auto again = f.learner("", "x-state");  // no workers: the replay has it all
  ASSERT_EQ(again->wait(60), 0) << f.log("learner.log");
  EXPECT_NE(f.log("learner.log").find("stored the missing report of batch 2"), std::string::npos)
      << f.log("learner.log");
  EXPECT_EQ(store_value(f, "x", "SELECT count(*) FROM batches WHERE experiment_id = 'lost';"), 2);
  EXPECT_EQ(store_value(f, "x",
                        "SELECT json_extract(policy_json, '$.policy_version') FROM batches "
                        "WHERE experiment_id = 'lost' AND batch = 1;"),
            2);
  EXPECT_GT(store_value(f, "x",
                        "SELECT length(warm_start_json) FROM batches WHERE experiment_id = "
                        "'lost' AND batch = 1;"),
            1000);
}

TEST(Claims, ABadLearnerIdOrRepublishIntervalExitsTwoNamingTheFlag) {
  Fixture f("claims-flags", 170);
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
      {{"--id", "../x"}, "--id must start with a letter or a digit, got '../x'"},
      {{"--id", "*"}, "--id must start with a letter or a digit, got '*'"},
      {{"--id", "l*"}, "--id may hold only"},
      {{"--id", ""}, "--id must not be empty"},
      {{"--id", std::string(129, 'l')}, "--id must be at most 128 characters"},
      {{"--republish-interval-s", "0"}, "--republish-interval-s must be a number between 0.001"},
      {{"--republish-interval-s", "nan"}, "--republish-interval-s must be a number"},
      {{"--republish-interval-s", "-1"}, "--republish-interval-s must be a number"},
      {{"--republish-interval-s", "inf"}, "--republish-interval-s must be a number"},
      {{"--republish-interval-s", "1e9"}, "--republish-interval-s must be a number"},
  };
  for (std::size_t i = 0; i < cases.size(); ++i) {
    std::vector<std::string> args = {"--domain", f.domain, "--state-dir", f.path("state")};
    args.insert(args.end(), cases[i].first.begin(), cases[i].first.end());
    const std::string log = numbered("flags", static_cast<int>(i)) + ".log";
    Process p(ACTIVESENSE_LEARNER, args, f.path(log));
    EXPECT_EQ(p.wait(20), 2) << cases[i].second << "\n" << f.log(log);
    EXPECT_NE(f.log(log).find(cases[i].second), std::string::npos) << f.log(log);
  }
  EXPECT_FALSE(fs::exists(f.path("state")));
}

TEST(Claims, AnEvaluationIsRepublishedUntilAcknowledged) {
  Fixture f("claims-evaluation", 171);
  FakeApi api(171);
  auto a = learner_named(f, "learner-a", {"--republish-interval-s", "0.2", "--exit-when-done"});
  auto w = f.worker("w1");
  Submitter submitter(171);
  // Tiny: one baseline with two candidates, two strategies evaluated.
  const std::string config =
      R"({"name": "ev", "seed": 4, "training": {"episodes_per_batch": 3, "max_batches": 2,
          "max_iterations": 6}, "episode": {"time_limit_s": 20},
          "evaluation": {"tuning_episodes": 2, "evaluation_episodes": 2, "baselines": ["pointing"],
                         "tuning_values": [0.5, 1.5], "also": []}})";
  ASSERT_TRUE(submitter.submit("ev", config, "", "learner-a", 1));
  ASSERT_TRUE(submitter.wait_status(
      "ev", [](const Submitter::Seen& s) { return s.state == "SUCCEEDED"; }, 120))
      << f.log("learner-a.log");
  ASSERT_TRUE(api.ack("ev", 2, false));  // the batches are stored, the evaluation is not
  ASSERT_TRUE(eventually([&] {
    api.take("learner-a", 1);
    return api.evaluation_copies >= 3;
  })) << f.log("learner-a.log");
  EXPECT_TRUE(api.refused.empty()) << api.refused.front();
  const auto results = nlohmann::json::parse(api.last_results, nullptr, false);
  ASSERT_TRUE(results.is_object());
  EXPECT_EQ(results["evaluation"].size(), 2u);  // learned and pointing
  EXPECT_EQ(a->wait(0.5), -1);                  // not delivered yet
  ASSERT_TRUE(api.ack("ev", 2, true));
  EXPECT_EQ(a->wait(30), 0) << f.log("learner-a.log");
}

}  // namespace
}  // namespace activesense
