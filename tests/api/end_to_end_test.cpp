// The API with real learners and workers on loopback DDS: submit → PENDING → RUNNING →
// SUCCEEDED with the weights of `activesense train` bit for bit; the API killed with SIGKILL right
// after a 201 and again mid-run (every batch stored once); a learner killed with SIGKILL (the
// experiment moves to another learner and ends with the same weights; with max_attempts 1 it
// ends FAILED with the reason). Small: 4 episodes a batch, 3 batches.
#include "api_harness.hpp"
#include "support/eventually.hpp"

namespace activesense::api_test {
namespace {

// The whole protocol, tiny: tuning one pointing threshold on 2 episodes, then the learned policy
// and tuned pointing on 3 evaluation episodes (`train` ignores the section; its weights are the
// same).
const Json kConfig = {{"training", {{"max_batches", 3}, {"episodes_per_batch", 4}}},
                      {"evaluation",
                       {{"tuning_episodes", 2},
                        {"evaluation_episodes", 3},
                        {"baselines", {"pointing"}},
                        {"tuning_values", {1.0}},
                        {"also", Json::array()}}}};

constexpr testing_support::Eventually eventually{60, std::chrono::milliseconds(50)};

struct Cluster {
  fs::path dir;
  std::string domain;
  std::map<std::string, std::unique_ptr<ChildProcess>> processes;
  Cluster(const std::string& name, int domain_id)
      : dir(fresh_dir(name)), domain(std::to_string(domain_id)) {}
  void learner(const std::string& id) {
    processes[id] = std::make_unique<ChildProcess>(
        ACTIVESENSE_LEARNER,
        std::vector<std::string>{"--domain", domain, "--id", id, "--state-dir",
                                 (dir / ("state-" + id)).string(), "--worker-timeout-s", "1.5",
                                 "--solver-threads", "1"},
        (dir / (id + ".log")).string());
  }
  void worker(const std::string& id) {
    processes[id] = std::make_unique<ChildProcess>(
        ACTIVESENSE_WORKER, std::vector<std::string>{"--domain", domain, "--id", id},
        (dir / (id + ".log")).string());
  }
  // SIGKILL (the child's destructor), as `kill -9`.
  void kill(const std::string& id) { processes.erase(id); }
  std::string logs() const {
    std::string out;
    for (const auto& [id, p] : processes) out += "--- " + id + "\n" + p->log();
    return out;
  }
};

std::vector<double> train_weights(const fs::path& dir) {
  std::ofstream(dir / "train-config.json") << kConfig.dump();
  ChildProcess train(ACTIVESENSE_CLI,
                     {"train", "--out", (dir / "train").string(), "--overwrite", "--config",
                      (dir / "train-config.json").string()},
                     (dir / "train.log").string());
  EXPECT_EQ(train.wait(300), 0) << train.log();
  std::ifstream in(dir / "train" / "policy.json");
  const Json j = Json::parse(in, nullptr, false);
  return j.is_object() ? j["weights"].get<std::vector<double>>() : std::vector<double>{};
}

Json get_json(const ApiProcess& api, const std::string& path) {
  return body_of(api.client()->Get(path.c_str()));
}

std::vector<double> latest_weights(const ApiProcess& api, const std::string& id) {
  auto r = api.client()->Get(("/api/v1/experiments/" + id + "/policies/latest").c_str());
  if (!r || r->status != 200) return {};
  return Json::parse(r->body)["weights"].get<std::vector<double>>();
}

TEST(ApiEndToEnd, SubmitRunsToSucceededWithTheWeightsOfTrain) {
  Cluster cl("e2e", 153);
  const auto expected = train_weights(cl.dir);
  ASSERT_FALSE(expected.empty());
  ApiProcess api(cl.dir, {"--domain", cl.domain});
  ASSERT_TRUE(api.up());
  const std::string id = submit_ok(*api.client(), Json{{"config", kConfig}});
  const std::string path = "/api/v1/experiments/" + id;
  EXPECT_EQ(get_json(api, path)["state"], "PENDING");
  cl.learner("learner-1");
  cl.worker("w1");
  cl.worker("w2");
  ASSERT_TRUE(eventually([&] { return get_json(api, path)["state"] != "PENDING"; }));
  ASSERT_TRUE(eventually([&] { return get_json(api, path)["state"] == "SUCCEEDED"; }))
      << get_json(api, path).dump() << cl.logs();
  const Json e = get_json(api, path);
  EXPECT_EQ(e["learner_id"], "learner-1");
  EXPECT_EQ(e["attempts"], 1);
  EXPECT_EQ(e["progress"]["batches_done"], 3);
  EXPECT_FALSE(e["finished_at"].is_null());
  const Json curve = get_json(api, path + "/batches");
  EXPECT_EQ(curve["batches"].size(), 3u);
  EXPECT_EQ(get_json(api, path + "/policies")["policies"].size(), 3u);
  EXPECT_EQ(latest_weights(api, id), expected);
  auto w = api.client()->Get((path + "/warm-start").c_str());
  ASSERT_TRUE(w);
  EXPECT_EQ(w->status, 200);
  // The evaluation ran on the workers: learned and tuned pointing on the same seeds, paired.
  const Json evaluations = get_json(api, path + "/evaluations")["evaluations"];
  ASSERT_EQ(evaluations.size(), 1u) << evaluations.dump();
  const Json& results = evaluations[0];
  ASSERT_EQ(results["evaluation"].size(), 2u) << results.dump();
  EXPECT_EQ(results["evaluation"][0]["policy"], "learned");
  EXPECT_EQ(results["evaluation"][0]["summary"]["episodes"], 3);
  EXPECT_EQ(results["evaluation"][1]["summary"]["episodes"], 3);
  ASSERT_EQ(results["tuning"].size(), 1u);
  EXPECT_EQ(results["tuning"][0]["strategy"], "pointing");
  ASSERT_EQ(results["paired"].size(), 1u);
  EXPECT_EQ(results["paired"][0]["a"], "learned");
  EXPECT_EQ(results["paired"][0]["episodes"], 3);
  // Warm-started from it (found by a user's probe: its reports, whose policies are versions
  // batch + 2, were refused and it ended SUCCEEDED with no batch stored): every batch and policy.
  const Json warm_config = {{"training", {{"max_batches", 2}, {"episodes_per_batch", 4}}},
                            {"evaluation", {{"enabled", false}}}};
  const std::string warm = submit_ok(
      *api.client(), Json{{"config", warm_config}, {"warm_start_from", {{"experiment_id", id}}}});
  const std::string warm_path = "/api/v1/experiments/" + warm;
  ASSERT_TRUE(eventually([&] { return get_json(api, warm_path)["state"] == "SUCCEEDED"; }))
      << get_json(api, warm_path).dump() << cl.logs();
  EXPECT_EQ(get_json(api, warm_path + "/batches")["batches"].size(), 2u);
  std::vector<std::int64_t> versions;
  const Json warm_policies = get_json(api, warm_path + "/policies");
  for (const Json& p : warm_policies["policies"])
    versions.push_back(p["version"].get<std::int64_t>());
  EXPECT_EQ(versions, (std::vector<std::int64_t>{2, 3}));
  EXPECT_EQ(latest_weights(api, warm).size(), expected.size());
}

TEST(ApiEndToEnd, ApiKilledAfterA201AndMidRunStoresEveryBatchOnce) {
  Cluster cl("e2e-api-kill", 154);
  const auto expected = train_weights(cl.dir);
  cl.learner("learner-1");
  cl.worker("w1");
  cl.worker("w2");
  std::string id;
  {
    ApiProcess api(cl.dir, {"--domain", cl.domain}, "api-1");
    ASSERT_TRUE(api.up());
    id = submit_ok(*api.client(), Json{{"config", kConfig}});
    ASSERT_FALSE(id.empty());
  }  // SIGKILL right after the 201
  const std::string path = "/api/v1/experiments/" + id;
  {
    ApiProcess api(cl.dir, {"--domain", cl.domain}, "api-2");
    ASSERT_TRUE(api.up());
    EXPECT_EQ(get_json(api, path)["id"], id);
    ASSERT_TRUE(eventually([&] { return get_json(api, path)["progress"]["batches_done"] >= 1; }))
        << cl.logs();
  }  // SIGKILL mid-run
  ApiProcess api(cl.dir, {"--domain", cl.domain}, "api-3");
  ASSERT_TRUE(api.up());
  ASSERT_TRUE(eventually([&] { return get_json(api, path)["state"] == "SUCCEEDED"; }))
      << get_json(api, path).dump() << cl.logs();
  // Every batch once: 0, 1, 2, and their policies 1, 2, 3.
  ASSERT_TRUE(eventually([&] { return count_rows(api.db_path(), "batches") == 3; }));
  const Json curve = get_json(api, path + "/batches");
  ASSERT_EQ(curve["batches"].size(), 3u);
  for (int b = 0; b < 3; ++b) EXPECT_EQ(curve["batches"][b]["batch"], b);
  EXPECT_EQ(count_rows(api.db_path(), "policies"), 3);
  EXPECT_EQ(latest_weights(api, id), expected);
}

TEST(ApiEndToEnd, ALearnerKilledHandsItsExperimentToAnotherWithTheSameWeights) {
  Cluster cl("e2e-learner-kill", 155);
  const auto expected = train_weights(cl.dir);
  ApiProcess api(cl.dir, {"--domain", cl.domain, "--learner-timeout-s", "1.5"});
  ASSERT_TRUE(api.up());
  cl.learner("learner-a");
  cl.learner("learner-b");
  cl.worker("w1");
  cl.worker("w2");
  const std::string id = submit_ok(*api.client(), Json{{"config", kConfig}});
  const std::string path = "/api/v1/experiments/" + id;
  ASSERT_TRUE(eventually([&] { return get_json(api, path)["state"] == "RUNNING"; }));
  const std::string first = get_json(api, path)["learner_id"];
  ASSERT_TRUE(first == "learner-a" || first == "learner-b") << first;
  cl.kill(first);
  ASSERT_TRUE(eventually([&] { return get_json(api, path)["state"] == "SUCCEEDED"; }))
      << get_json(api, path).dump() << cl.logs();
  const Json e = get_json(api, path);
  EXPECT_NE(e["learner_id"], first);
  EXPECT_EQ(e["attempts"], 2);
  EXPECT_EQ(count_rows(api.db_path(), "batches"), 3);
  EXPECT_EQ(latest_weights(api, id), expected);
}

TEST(ApiEndToEnd, WithMaxAttemptsOneALearnerKilledEndsFailedWithTheReason) {
  Cluster cl("e2e-learner-fail", 156);
  ApiProcess api(cl.dir, {"--domain", cl.domain, "--learner-timeout-s", "1"});
  ASSERT_TRUE(api.up());
  cl.learner("learner-a");
  const std::string id = submit_ok(*api.client(), Json{{"config", kConfig}, {"max_attempts", 1}});
  const std::string path = "/api/v1/experiments/" + id;
  ASSERT_TRUE(eventually([&] { return get_json(api, path)["state"] == "RUNNING"; }));
  cl.kill("learner-a");
  ASSERT_TRUE(eventually([&] { return get_json(api, path)["state"] == "FAILED"; }));
  EXPECT_EQ(get_json(api, path)["error"], "learner learner-a stopped heartbeating; attempt 1 of 1");
}

}  // namespace
}  // namespace activesense::api_test
