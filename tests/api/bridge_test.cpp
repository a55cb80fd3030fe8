// activesense-api over DDS with a learner played by the test (a real DDS peer on loopback): claims
// (PENDING until a learner heartbeats, then RUNNING under it), stop from RUNNING, DELETE of a
// running experiment refused, only the assigned (learner, attempt) heard, batches and policies
// stored once with their Acks, ETag / 304 / latest moving, a finished state that never changes,
// re-queueing on silence to another learner and FAILED after max_attempts.
#include <atomic>
#include <map>

#include "api_harness.hpp"
#include "dds/dds.hpp"
#include "policy/policy_file.hpp"
#include "support/eventually.hpp"
#include "wire/messages.hpp"
#include "wire/topics.hpp"

namespace activesense::api_test {
namespace {

constexpr testing_support::Eventually eventually{20, std::chrono::milliseconds(20)};

std::string read_text(const fs::path& p) {
  std::ifstream in(p);
  return std::string((std::istreambuf_iterator<char>(in)), {});
}

// Policy files and a warm start of a real (tiny) training run, made once by `activesense train`.
struct TrainedFiles {
  std::vector<std::string> policies;  // v1, v2
  std::string warm_start;
};
const TrainedFiles& trained() {
  static const TrainedFiles files = [] {
    const fs::path dir = fresh_dir("bridge-train");
    std::ofstream(dir / "c.json") << small_config(2).dump();
    ChildProcess p(ACTIVESENSE_CLI,
                   {"train", "--config", (dir / "c.json").string(), "--out", (dir / "out").string(),
                    "--threads", "1"},
                   (dir / "train.log").string());
    EXPECT_EQ(p.wait(120), 0) << p.log();
    TrainedFiles f;
    for (int v = 1; v <= 2; ++v)
      f.policies.push_back(
          read_text(dir / "out" / "policies" / ("policy-v" + std::to_string(v) + ".json")));
    f.warm_start = read_text(dir / "out" / "warm_start.json");
    return f;
  }();
  return files;
}

// The policy file as a learner of experiment `id` sends it.
std::string policy_for(const std::string& id, int version) {
  Json j = Json::parse(trained().policies.at(static_cast<std::size_t>(version - 1)));
  j["experiment"] = id;
  return j.dump();
}

// A learner played by the test: heartbeats on its own thread, reads claims and acks, sends what
// a learner sends.
class FakeLearners {
 public:
  explicit FakeLearners(int domain) {
    dds::DomainOptions o;
    o.domain_id = static_cast<std::uint32_t>(domain);
    participant_ = std::move(dds::Participant::create(o).value());
    heartbeat_ = std::move(
        dds::open_writer<activesense_msg_Heartbeat>(*participant_, wire::kLearnerPartition)
            .value());
    status_ = std::move(dds::open_writer<activesense_msg_ExperimentStatus>(*participant_).value());
    report_ = std::move(dds::open_writer<activesense_msg_BatchReport>(*participant_).value());
    evaluation_ = std::move(dds::open_writer<activesense_msg_Evaluation>(*participant_).value());
    claims_ = std::move(dds::open_reader<activesense_msg_Experiment>(*participant_).value());
    acks_ = std::move(dds::open_reader<activesense_msg_Ack>(*participant_).value());
    beat_ = std::thread([this] {
      std::uint64_t seq = 0;
      while (!closing_) {
        {
          std::lock_guard lock(mutex_);
          for (const auto& id : beating_) {
            const wire::Heartbeat h{id, wire::Role::kLearner, ++seq, 0};
            const auto m = to_message(h);
            (void)heartbeat_.write(m);
          }
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
      }
    });
  }
  ~FakeLearners() {
    closing_ = true;
    beat_.join();
  }
  void beat(const std::string& id, bool on) {
    std::lock_guard lock(mutex_);
    if (on)
      beating_.insert(id);
    else
      beating_.erase(id);
  }
  // The latest claim of each experiment and the latest ack.
  std::optional<wire::Experiment> claim(const std::string& id) {
    (void)claims_.take([&](const activesense_msg_Experiment& m) {
      auto e = wire::decode_experiment(m);
      if (e) claims.insert_or_assign(e->id.str(), e.value());
    });
    auto it = claims.find(id);
    if (it == claims.end()) return std::nullopt;
    return it->second;
  }
  std::optional<wire::Ack> ack(const std::string& id) {
    (void)acks_.take([&](const activesense_msg_Ack& m) {
      auto a = wire::decode_ack(m);
      if (a) acks.insert_or_assign(a->experiment.str(), a.value());
    });
    auto it = acks.find(id);
    if (it == acks.end()) return std::nullopt;
    return it->second;
  }
  void status(const std::string& id, const std::string& learner, int attempt,
              wire::ExperimentState state, int batches_done, std::uint64_t episodes = 0,
              std::uint64_t rejected = 0, std::uint64_t unordered = 0) {
    wire::ExperimentStatus s{wire::ExperimentId::parse(id).value(),
                             state,
                             batches_done,
                             2,
                             batches_done,
                             episodes,
                             rejected,
                             "",
                             learner,
                             attempt,
                             wire::is_final(state) ? wire::Phase::kDone : wire::Phase::kTraining,
                             0,
                             0};
    s.unordered_samples = unordered;
    const auto m = to_message(s);
    ASSERT_TRUE(status_.write(m));
  }
  void report(const std::string& id, const std::string& learner, int attempt, int batch,
              const std::string& warm_start = "") {
    const std::string policy = policy_for(id, batch + 1);
    wire::BatchReport r{wire::ExperimentId::parse(id).value(),
                        batch,
                        Json{{"batch", batch}}.dump(),
                        learner,
                        attempt,
                        policy,
                        warm_start};
    const auto m = to_message(r);
    ASSERT_TRUE(report_.write(m));
  }
  void evaluation(const std::string& id, const std::string& learner, int attempt,
                  const Json& results) {
    const wire::Evaluation e{wire::ExperimentId::parse(id).value(), learner, attempt,
                             results.dump()};
    const auto m = to_message(e);
    ASSERT_TRUE(evaluation_.write(m));
  }
  std::map<std::string, wire::Experiment> claims;
  std::map<std::string, wire::Ack> acks;

 private:
  std::unique_ptr<dds::Participant> participant_;
  dds::Writer<activesense_msg_Heartbeat> heartbeat_;
  dds::Writer<activesense_msg_ExperimentStatus> status_;
  dds::Writer<activesense_msg_BatchReport> report_;
  dds::Writer<activesense_msg_Evaluation> evaluation_;
  dds::Reader<activesense_msg_Experiment> claims_;
  dds::Reader<activesense_msg_Ack> acks_;
  std::mutex mutex_;
  std::set<std::string> beating_;
  std::atomic<bool> closing_{false};
  std::thread beat_;
};

Json get_json(httplib::Client& c, const std::string& path) { return body_of(c.Get(path.c_str())); }

TEST(ApiBridge, ClaimsStopDeletePoliciesAndAFinishedStateThatNeverChanges) {
  ASSERT_EQ(trained().policies.size(), 2u);
  const int domain = 151;
  ApiProcess api(fresh_dir("bridge"), {"--domain", std::to_string(domain)});
  ASSERT_TRUE(api.up());
  FakeLearners learners(domain);
  auto c = api.client();
  const std::string id = submit_ok(*c, Json{{"config", small_config(2)}});
  const std::string path = "/api/v1/experiments/" + id;
  // No learner: it stays PENDING.
  std::this_thread::sleep_for(std::chrono::milliseconds(600));
  EXPECT_EQ(get_json(*c, path)["state"], "PENDING");
  learners.beat("fake-a", true);
  ASSERT_TRUE(eventually([&] { return get_json(*c, path)["state"] == "RUNNING"; }));
  Json e = get_json(*c, path);
  EXPECT_EQ(e["learner_id"], "fake-a");
  EXPECT_EQ(e["attempts"], 1);
  EXPECT_FALSE(e["started_at"].is_null());
  // The learner's counts of what it did not store, in the experiment and in /metrics.
  ASSERT_TRUE(eventually([&] {
    learners.status(id, "fake-a", 1, wire::ExperimentState::kRunning, 0, 4, 3, 5);
    return get_json(*c, path)["progress"]["unordered_samples"] == 5;
  })) << get_json(*c, path).dump();
  e = get_json(*c, path);
  EXPECT_EQ(e["progress"]["episodes_stored"], 4);
  EXPECT_EQ(e["progress"]["rejected_samples"], 3);
  const std::string metrics = c->Get("/metrics")->body;
  EXPECT_NE(metrics.find("activesense_samples_rejected_total 3\n"), std::string::npos) << metrics;
  EXPECT_NE(metrics.find("activesense_samples_unordered_total 5\n"), std::string::npos) << metrics;
  ASSERT_TRUE(eventually([&] {
    auto cl = learners.claim(id);
    return cl && cl->learner_id == "fake-a" && cl->attempt == 1 &&
           cl->state == wire::ExperimentState::kRunning;
  }));
  // A running experiment cannot be deleted.
  auto r = c->Delete(path.c_str());
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 409);
  // Another learner's and another attempt's words are not heard.
  learners.status(id, "fake-b", 1, wire::ExperimentState::kSucceeded, 2);
  learners.status(id, "fake-a", 2, wire::ExperimentState::kFailed, 2);
  learners.report(id, "fake-b", 1, 0);
  // The assigned learner's are.
  learners.status(id, "fake-a", 1, wire::ExperimentState::kRunning, 1, 8);
  ASSERT_TRUE(eventually([&] { return get_json(*c, path)["progress"]["batches_done"] == 1; }));
  EXPECT_EQ(get_json(*c, path)["state"], "RUNNING");
  EXPECT_EQ(get_json(*c, path)["phase"], "training");
  EXPECT_EQ(count_rows(api.db_path(), "batches"), 0);
  learners.report(id, "fake-a", 1, 0);
  ASSERT_TRUE(eventually([&] {
    auto a = learners.ack(id);
    return a && a->batches_stored == 1;
  }));
  // Policy v1: a strong ETag, 304 on If-None-Match, the same ETag on every read.
  r = c->Get((path + "/policies/latest").c_str());
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  const std::string etag_v1 = r->get_header_value("ETag");
  EXPECT_EQ(etag_v1.rfind("\"sha256-", 0), 0u);
  EXPECT_EQ(r->body, policy_for(id, 1));
  EXPECT_TRUE(policy_from_json(Json::parse(r->body)));
  r = c->Get((path + "/policies/latest").c_str(), httplib::Headers{{"If-None-Match", etag_v1}});
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 304);
  EXPECT_TRUE(r->body.empty());
  // The republished batch lands once; the next one moves latest.
  learners.report(id, "fake-a", 1, 0);
  learners.report(id, "fake-a", 1, 1, trained().warm_start);
  ASSERT_TRUE(eventually([&] {
    auto a = learners.ack(id);
    return a && a->batches_stored == 2;
  }));
  EXPECT_EQ(count_rows(api.db_path(), "batches"), 2);
  EXPECT_EQ(count_rows(api.db_path(), "policies"), 2);
  r = c->Get((path + "/policies/latest").c_str(), httplib::Headers{{"If-None-Match", etag_v1}});
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_NE(r->get_header_value("ETag"), etag_v1);
  EXPECT_EQ(r->get_header_value("X-Policy-Version"), "2");
  r = c->Get((path + "/policies/1").c_str());
  ASSERT_TRUE(r);
  EXPECT_EQ(r->get_header_value("ETag"), etag_v1);
  const Json list = get_json(*c, path + "/policies");
  ASSERT_EQ(list["policies"].size(), 2u);
  for (const auto& p : list["policies"]) {
    auto one = c->Get((path + "/policies/" + std::to_string(p["version"].get<int>())).c_str());
    ASSERT_TRUE(one);
    auto parsed = policy_from_json(Json::parse(one->body));
    ASSERT_TRUE(parsed) << parsed.error();
    EXPECT_EQ(parsed->policy_version, p["version"].get<int>());
  }
  // The batches, paged one at a time.
  const Json page1 = get_json(*c, path + "/batches?max_results=1");
  ASSERT_EQ(page1["batches"].size(), 1u);
  EXPECT_EQ(page1["batches"][0]["batch"], 0);
  const Json page2 = get_json(*c, path + "/batches?max_results=1&page_token=" +
                                      page1["next_page_token"].get<std::string>());
  ASSERT_EQ(page2["batches"].size(), 1u);
  EXPECT_EQ(page2["batches"][0]["batch"], 1);
  EXPECT_FALSE(page2.contains("next_page_token"));
  // The warm start: the bytes as sent, or gzip'd.
  r = c->Get((path + "/warm-start").c_str());
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(r->body, trained().warm_start);
  EXPECT_EQ(r->get_header_value("Content-Type"), "application/octet-stream");
  // Gzip'd when asked for.
  {
    auto raw = api.client();
    raw->set_decompress(false);
    r = raw->Get((path + "/warm-start").c_str(), httplib::Headers{{"Accept-Encoding", "gzip"}});
    ASSERT_TRUE(r);
    EXPECT_EQ(r->get_header_value("Content-Encoding"), "gzip");
    ASSERT_GE(r->body.size(), 2u);
    EXPECT_EQ(static_cast<unsigned char>(r->body[0]), 0x1f);
    EXPECT_EQ(static_cast<unsigned char>(r->body[1]), 0x8b);
  }
  // Another experiment may start from this one's final A, b and weights (version 2 only).
  r = post_json(*c, "/api/v1/experiments",
                Json{{"config", small_config(2)},
                     {"warm_start_from", {{"experiment_id", id}, {"policy_version", 1}}}});
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 400);
  EXPECT_NE(body_of(r)["message"].get<std::string>().find("must be 2"), std::string::npos);
  const std::string warm =
      submit_ok(*c, Json{{"config", small_config(2)},
                         {"warm_start_from", {{"experiment_id", id}, {"policy_version", 2}}}});
  ASSERT_TRUE(eventually([&] {
    auto cl = learners.claim(warm);
    return cl && cl->warm_start_json == trained().warm_start;
  }));
  // The evaluation, from the assigned learner only, acknowledged.
  learners.evaluation(id, "fake-b", 1, Json{{"evaluation", "not this"}});
  learners.evaluation(id, "fake-a", 1, Json{{"evaluation", Json::array()}, {"paired", 1}});
  ASSERT_TRUE(eventually([&] {
    auto a = learners.ack(id);
    return a && a->evaluation_stored;
  }));
  const Json evals = get_json(*c, path + "/evaluations");
  ASSERT_EQ(evals["evaluations"].size(), 1u);
  EXPECT_EQ(evals["evaluations"][0]["paired"], 1);
  // Stop from RUNNING: the learner is told, and a late SUCCEEDED changes nothing.
  r = c->Post((path + "/stop").c_str(), "", "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(body_of(r)["state"], "STOPPED");
  ASSERT_TRUE(eventually([&] {
    auto cl = learners.claim(id);
    return cl && cl->state == wire::ExperimentState::kStopped && cl->learner_id == "fake-a";
  }));
  learners.status(id, "fake-a", 1, wire::ExperimentState::kSucceeded, 2);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  EXPECT_EQ(get_json(*c, path)["state"], "STOPPED");
  r = c->Delete(path.c_str());
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(count_rows(api.db_path(), "policies"), 0);
  // The workers listing shows the learner.
  const Json w = get_json(*c, "/api/v1/workers");
  // (the second experiment, started warm, runs on fake-a too)
  ASSERT_EQ(w["workers"].size(), 1u);
  EXPECT_EQ(w["workers"][0]["process_id"], "fake-a");
  EXPECT_EQ(w["workers"][0]["role"], "learner");
  EXPECT_EQ(w["workers"][0]["live"], true);
}

TEST(ApiBridge, ASilentLearnersExperimentIsRequeuedThenFailsAfterMaxAttempts) {
  const int domain = 152;
  ApiProcess api(fresh_dir("bridge-silence"),
                 {"--domain", std::to_string(domain), "--learner-timeout-s", "1"});
  ASSERT_TRUE(api.up());
  FakeLearners learners(domain);
  auto c = api.client();
  learners.beat("fake-a", true);
  const std::string twice = submit_ok(*c, Json{{"config", small_config(2)}, {"max_attempts", 2}});
  const std::string once = submit_ok(*c, Json{{"config", small_config(2)}, {"max_attempts", 1}});
  const std::string p2 = "/api/v1/experiments/" + twice, p1 = "/api/v1/experiments/" + once;
  ASSERT_TRUE(eventually([&] {
    return get_json(*c, p2)["learner_id"] == "fake-a" && get_json(*c, p1)["learner_id"] == "fake-a";
  }));
  // fake-a goes silent; fake-b is live: the one with attempts left moves to it.
  learners.beat("fake-b", true);
  learners.beat("fake-a", false);
  ASSERT_TRUE(eventually([&] { return get_json(*c, p2)["learner_id"] == "fake-b"; }));
  Json e = get_json(*c, p2);
  EXPECT_EQ(e["state"], "RUNNING");
  EXPECT_EQ(e["attempts"], 2);
  ASSERT_TRUE(eventually([&] {
    auto cl = learners.claim(twice);
    return cl && cl->learner_id == "fake-b" && cl->attempt == 2;
  }));
  ASSERT_TRUE(eventually([&] { return get_json(*c, p1)["state"] == "FAILED"; }));
  EXPECT_EQ(get_json(*c, p1)["error"], "learner fake-a stopped heartbeating; attempt 1 of 1");
  // The old attempt's reports are not stored.
  learners.report(twice, "fake-a", 1, 0);
  learners.report(twice, "fake-b", 2, 0);
  ASSERT_TRUE(eventually([&] {
    auto a = learners.ack(twice);
    return a && a->batches_stored == 1;
  }));
  EXPECT_EQ(count_rows(api.db_path(), "batches"), 1);
  // fake-b goes silent too with no other learner: FAILED at its last attempt.
  learners.beat("fake-b", false);
  ASSERT_TRUE(eventually([&] { return get_json(*c, p2)["state"] == "FAILED"; }));
  EXPECT_EQ(get_json(*c, p2)["error"], "learner fake-b stopped heartbeating; attempt 2 of 2");
}

}  // namespace
}  // namespace activesense::api_test
