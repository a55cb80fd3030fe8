// The secure mode (DDS Security with Cyclone's plugins, certificates from scripts/make-certs) on
// loopback, DDS domain 230 (used by no other test): a secure cluster (an API, the api identity
// submitting through submit-dds, a learner, two workers with identities of their own) runs an
// experiment to the weights of `activesense train`, while a participant without a certificate,
// one with a certificate of another CA and worker-0's identity trying to publish a policy or an
// experiment, to beat as a learner or as worker-1, to write in worker-1's partition or to report
// under worker-1's name change nothing the learner holds or publishes nor the API's view of live
// learners; the learner and the API log the refusals. Bad security directories (a key of another
// identity among them) and a worker --id other than its certificate's are refused before
// anything starts.
#include <cmath>

#include "episode/batch.hpp"
#include "service_harness.hpp"
#include "support/eventually.hpp"

#include "api_metrics.hpp"  // after the harness (Eigen before httplib)

namespace activesense::service_test {
namespace {

constexpr int kDomain = 230;
constexpr const char* kConfig =
    R"({"evaluation": {"enabled": false},
        "name": "sec", "seed": 5, "training": {"episodes_per_batch": 4, "max_batches": 2,
        "max_iterations": 4}})";

// scripts/make-certs DIR ARGS...; true when it succeeded.
bool make_certs(const Fixture& f, const std::string& dir, std::vector<std::string> args = {}) {
  args.insert(args.begin(), {ACTIVESENSE_MAKE_CERTS, f.path(dir)});
  Process p("/bin/bash", args, f.path("make-certs.log"));
  return p.wait(60) == 0;
}

dds::DomainOptions secure_options(const Fixture& f, const std::string& dir,
                                  const std::string& role) {
  dds::DomainOptions o;
  o.domain_id = kDomain;
  if (!dir.empty()) o.security = {f.path(dir), role, "", ""};
  return o;
}

constexpr testing_support::Eventually eventually{30, std::chrono::milliseconds(10)};

// A genuine-looking first episode of the experiment (seed right for index 0).
void forge_episode(const std::string& worker, wire::EpisodeMessage& m) {
  EpisodeResult e;
  e.seed = episode_seed(5, 0);
  e.states.resize(3);
  e.actions = {SensingAction::kLookAtBall, SensingAction::kLookAtMarker1};
  e.rewards = {-0.05, -5.05};
  e.outcome = Outcome::kLostBall;
  encode_episode({"sec", 0, worker, 0}, e, m);
}

TEST(SecureMode, OutsidersAndOtherWorkersChangeNothingAndASecureClusterRunsTheExperiment) {
  Fixture f("secure", kDomain);
  ASSERT_TRUE(make_certs(f, "certs", {"--workers", "2"})) << f.log("make-certs.log");
  ASSERT_TRUE(make_certs(f, "other")) << f.log("make-certs.log");
  const std::string config = f.write("small.json", kConfig);
  const auto expected = train_weights(f, config);
  ASSERT_FALSE(expected.empty());

  Process api(ACTIVESENSE_API,
              {"--listen", "127.0.0.1:0", "--port-file", f.path("api.port"), "--db",
               f.path("api.sqlite"), "--domain", f.domain, "--dds-security-dir",
               f.path("certs/api")},
              f.path("api.log"));
  auto learner = f.learner("", "state", {"--dds-security-dir", f.path("certs/learner")});
  // The api identity submits (submit-dds joins DDS as the API does).
  Process submit(ACTIVESENSE_CLI,
                 {"submit-dds", config, "--domain", f.domain, "--dds-security-dir",
                  f.path("certs/api")},
                 f.path("submit.log"));
  ASSERT_EQ(submit.wait(60), 0) << f.log("submit.log") << f.log("learner.log");
  ASSERT_TRUE(wait_status(f, "state", "sec", [](const nlohmann::json& s) {
    return s["state"] == "RUNNING";
  })) << f.log("learner.log");
  // The API sees the one learner.
  ASSERT_TRUE(eventually([&] {
    return api_metrics(f).find("activesense_processes_live{role=\"learner\"} 1\n") !=
           std::string::npos;
  })) << api_metrics(f) << f.log("api.log");
  // 1. No certificate: it hears nothing and is heard by no one. Its phase ends before any secure
  // participant of the test's exists: Cyclone 0.10.2 crashed (new_proxy_reader) in a process
  // holding a plain and a secure participant in one domain.
  {
    auto plain = dds::Participant::create(secure_options(f, "", ""));
    ASSERT_TRUE(plain) << plain.error();
    auto episodes = dds::open_writer<activesense_msg_EpisodeResult>(*plain.value());
    auto experiments = dds::open_writer<activesense_msg_Experiment>(*plain.value());
    auto policies_in = dds::open_reader<activesense_msg_Policy>(*plain.value());
    ASSERT_TRUE(episodes && experiments && policies_in);
    wire::EpisodeMessage m;
    forge_episode("mallory", m);
    ASSERT_TRUE(episodes->write(m.msg));
    activesense_msg_Experiment stop{};
    stop.experiment_id = dds::borrow_string("sec");
    stop.config_json = dds::borrow_string(kConfig);
    stop.warm_start_json = dds::borrow_string("");
    stop.learner_id = dds::borrow_string("*");
    stop.attempt = 9;
    stop.state = dds::borrow_string("STOPPED");
    ASSERT_TRUE(experiments->write(stop));
    // A plain submission finds no learner: the learner's reader never matches it.
    Process plain_submit(ACTIVESENSE_CLI,
                         {"submit-dds", f.write("other.json", kConfig), "--id", "sec2",
                          "--domain", f.domain, "--timeout", "3"},
                         f.path("plain-submit.log"));
    EXPECT_EQ(plain_submit.wait(60), 1) << f.log("plain-submit.log");
    EXPECT_NE(f.log("plain-submit.log").find("no learner on DDS domain"), std::string::npos)
        << f.log("plain-submit.log");
    // The learner's policy (version 0, kept for late joiners) did not reach it either.
    int policies_seen = 0;
    policies_in->take([&](const activesense_msg_Policy&) { ++policies_seen; });
    EXPECT_EQ(policies_seen, 0);
    EXPECT_EQ(episodes->matched_readers(), 0);
    EXPECT_EQ(experiments->matched_readers(), 0);
  }

  // 2. A certificate of another CA: a worker with its own CA's identity and permissions, which
  // would run (and store) episodes if the learner heard its heartbeats. Its own process: Cyclone
  // keeps one access-control plugin per domain and process, and a second CA in the test's
  // process made it check the genuine identities' permissions against the wrong one.
  Process foreign(ACTIVESENSE_WORKER,
                  {"--domain", f.domain, "--dds-security-dir", f.path("other/workers/worker-0")},
                  f.path("worker-foreign.log"));

  {
    // 3. worker-0's genuine identity: it may not create a policy or experiment writer, nor write
    // episodes or heartbeats anywhere but in its own partition.
    auto worker_id = dds::Participant::create(secure_options(f, "certs/workers/worker-0", "worker"));
    ASSERT_TRUE(worker_id) << worker_id.error();
    auto& P = *worker_id.value();
    const auto refused = [](const auto& writer) {
      return !writer && writer.error().find("Not Allowed By Security") != std::string::npos;
    };
    EXPECT_TRUE(refused(dds::open_writer<activesense_msg_Policy>(P)));
    EXPECT_TRUE(refused(dds::open_writer<activesense_msg_Experiment>(P)));
    EXPECT_TRUE(refused(dds::open_writer<activesense_msg_Heartbeat>(P, wire::kLearnerPartition)));
    EXPECT_TRUE(
        refused(dds::open_writer<activesense_msg_Heartbeat>(P, wire::worker_partition("worker-1"))));
    EXPECT_TRUE(refused(
        dds::open_writer<activesense_msg_EpisodeResult>(P, wire::worker_partition("worker-1"))));
    EXPECT_TRUE(refused(dds::open_writer<activesense_msg_EpisodeResult>(P)));
    EXPECT_TRUE(refused(
        dds::open_reader<activesense_msg_WorkOrder>(P, {}, wire::worker_partition("worker-1"))));
    // In its own partition it reaches the learner, which knows it as worker-0 whatever the sample
    // says: a sample under worker-1's name is rejected, its own without an order not stored.
    auto episodes =
        dds::open_writer<activesense_msg_EpisodeResult>(P, wire::worker_partition("worker-0"));
    ASSERT_TRUE(episodes) << episodes.error();
    auto beats = dds::open_writer<activesense_msg_Heartbeat>(P, wire::worker_partition("worker-0"));
    ASSERT_TRUE(beats) << beats.error();
    ASSERT_TRUE(eventually([&] { return episodes->matched_readers() > 0; }))
        << f.log("learner.log");
    ASSERT_TRUE(eventually([&] {
      return f.log("learner.log").find("Certificate not valid") != std::string::npos;
    })) << f.log("learner.log");

    wire::EpisodeMessage m;
    forge_episode("worker-1", m);
    ASSERT_TRUE(episodes->write(m.msg));
    forge_episode("worker-0", m);
    ASSERT_TRUE(episodes->write(m.msg));
    ASSERT_TRUE(episodes->wait_for_acks(10.0));
    ASSERT_TRUE(wait_status(f, "state", "sec", [](const nlohmann::json& s) {
      return s["rejected_samples"].get<int>() >= 1 && s["unordered_samples"].get<int>() >= 1;
    })) << f.log("learner.log");
    // Heartbeats as a learner and as worker-1, from worker-0's partition, for longer than the
    // API's and the learner's view of them takes to form.
    const std::string phantom = "phantom-learner", other = "worker-1";
    for (int i = 0; i < 20; ++i) {
      const wire::Heartbeat as_learner{phantom, wire::Role::kLearner,
                                       static_cast<std::uint64_t>(i), 0};
      const wire::Heartbeat as_other{other, wire::Role::kWorker, static_cast<std::uint64_t>(i), 0};
      ASSERT_TRUE(beats->write(wire::to_message(as_learner)));
      ASSERT_TRUE(beats->write(wire::to_message(as_other)));
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    ASSERT_TRUE(eventually([&] {
      const std::string log = f.log("api.log");
      return log.find("refused heartbeats of 'phantom-learner' as a learner, sent in worker "
                      "'worker-0''s partition") != std::string::npos &&
             log.find("refused heartbeats of 'worker-1' as a worker, sent in worker 'worker-0''s "
                      "partition") != std::string::npos;
    })) << f.log("api.log");
    const std::string metrics = api_metrics(f);
    EXPECT_NE(metrics.find("activesense_processes_live{role=\"learner\"} 1\n"), std::string::npos)
        << metrics;
    EXPECT_NE(metrics.find("activesense_processes_live{role=\"worker\"} 0\n"), std::string::npos)
        << metrics;
    EXPECT_NE(f.log("learner.log")
                  .find("refused heartbeats of 'worker-1' (role worker) sent by worker 'worker-0'"),
              std::string::npos)
        << f.log("learner.log");
    const auto s = status_of(f, "state", "sec");
    EXPECT_EQ(s["state"], "RUNNING");  // the outsider's STOPPED never arrived
    EXPECT_EQ(s["rejected_samples"], 1);
    EXPECT_EQ(s["unordered_samples"], 1);
    EXPECT_EQ(s["episodes_stored"], 0);
    EXPECT_EQ(s["policy_version"], 0);
    const std::string log = f.log("learner.log");
    EXPECT_NE(log.find("worker_id 'worker-1' sent by worker 'worker-0'"), std::string::npos) << log;
    EXPECT_NE(log.find("no order of this learner asked for it"), std::string::npos) << log;
  }

  foreign.terminate();
  EXPECT_EQ(foreign.wait(30), 0) << f.log("worker-foreign.log");
  EXPECT_NE(f.log("worker-foreign.log").find("stopping after 0 episodes"), std::string::npos)
      << f.log("worker-foreign.log");

  // Two honest workers, each with its own identity (the id is the certificate's), run the
  // experiment to the weights of `activesense train`.
  Process w0(ACTIVESENSE_WORKER,
             {"--domain", f.domain, "--dds-security-dir", f.path("certs/workers/worker-0")},
             f.path("worker-0.log"));
  Process w1(ACTIVESENSE_WORKER,
             {"--domain", f.domain, "--id", "worker-1", "--dds-security-dir",
              f.path("certs/workers/worker-1")},
             f.path("worker-1.log"));
  ASSERT_EQ(learner->wait(120), 0) << f.log("learner.log");
  const auto s = status_of(f, "state", "sec");
  EXPECT_EQ(s["state"], "SUCCEEDED");
  EXPECT_EQ(s["rejected_samples"], 1);
  EXPECT_EQ(weights_of(f.path("state/experiments/sec/policy.json")), expected);
  const auto rows = stored_episodes(f.path("state/samples.sqlite"), "sec");
  expect_every_index_once(rows, 8);
  for (const auto& [index, by] : rows) EXPECT_TRUE(by == "worker-0" || by == "worker-1") << by;
  EXPECT_NE(f.log("worker-0.log").find("activesense-worker[worker-0]"), std::string::npos)
      << f.log("worker-0.log");
  api.terminate();
  EXPECT_EQ(api.wait(30), 0) << f.log("api.log");
}

TEST(SecureMode, BadSecurityDirectoriesAreRefusedByEveryServiceBeforeItStarts) {
  Fixture f("secure-flags", kDomain);
  ASSERT_TRUE(make_certs(f, "certs")) << f.log("make-certs.log");
  ASSERT_TRUE(make_certs(f, "other")) << f.log("make-certs.log");
  // Run again on a complete directory it changes nothing; a half-made one is refused.
  const std::string ca_before = f.log("certs/ca.pem");
  ASSERT_TRUE(make_certs(f, "certs")) << f.log("make-certs.log");
  EXPECT_EQ(f.log("certs/ca.pem"), ca_before);
  fs::create_directories(f.path("half"));
  f.write("half/ca.pem", "x");
  EXPECT_FALSE(make_certs(f, "half"));
  EXPECT_EQ(f.log("half/ca.pem"), "x");
  for (const std::vector<std::string>& bad :
       {std::vector<std::string>{}, {f.path("d1"), "--days", "abc"}, {f.path("d2"), "--days"},
        {f.path("d3"), "--colour"}, {f.path("d4"), f.path("d5")},
        {f.path("d6"), "--worker", "../x"}, {f.path("d7"), "--worker"},
        {f.path("d8"), "--workers", "1001"}, {f.path("d9"), "--worker", "-w"},
        {f.path("d10"), "--worker", std::string(129, 'a')}}) {
    std::vector<std::string> argv = {ACTIVESENSE_MAKE_CERTS};
    argv.insert(argv.end(), bad.begin(), bad.end());
    Process p("/bin/bash", argv, f.path("make-certs-bad.log"));
    EXPECT_EQ(p.wait(30), 2) << f.log("make-certs-bad.log");
  }
  EXPECT_FALSE(fs::exists(f.path("d1")));

  // Asked for workers it lacks, it adds them with the same CA and changes nothing else.
  const std::string worker0_before = f.log("certs/workers/worker-0/cert.pem");
  ASSERT_TRUE(make_certs(f, "certs", {"--worker", "w", "--worker", "v"}))
      << f.log("make-certs.log");
  EXPECT_EQ(f.log("certs/ca.pem"), ca_before);
  EXPECT_EQ(f.log("certs/workers/worker-0/cert.pem"), worker0_before);
  EXPECT_TRUE(fs::is_regular_file(f.path("certs/workers/v/permissions.p7s")));
  const auto copy_role = [&](const std::string& name) {
    fs::copy(f.path("certs/workers/w"), f.path(name), fs::copy_options::recursive);
    return f.path(name);
  };
  const std::string no_key = copy_role("no-key");
  fs::remove(no_key + "/key.pem");
  const std::string foreign_cert = copy_role("foreign-cert");
  fs::copy_file(f.path("other/workers/worker-0/cert.pem"), foreign_cert + "/cert.pem",
                fs::copy_options::overwrite_existing);
  const std::string garbage = copy_role("garbage");
  f.write("garbage/cert.pem", "-----BEGIN CERTIFICATE-----\nnot base64 !\n");
  const std::string huge = copy_role("huge");
  f.write("huge/governance.p7s", std::string((1u << 20) + 1, 'x'));
  const std::string other_key = copy_role("other-key");
  fs::copy_file(f.path("certs/workers/v/key.pem"), other_key + "/key.pem",
                fs::copy_options::overwrite_existing);
  const std::string garbage_key = copy_role("garbage-key");
  f.write("garbage-key/key.pem", "-----BEGIN PRIVATE KEY-----\nnot base64 !\n");
  const std::string dir_as_file = copy_role("dir-as-file");
  fs::remove(dir_as_file + "/permissions.p7s");
  fs::create_directories(dir_as_file + "/permissions.p7s");
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
      {{"--dds-security-dir", ""}, "--dds-security-dir must not be empty"},
      {{"--dds-security-dir", f.path("nowhere")}, "is not a directory"},
      {{"--dds-security-dir", no_key}, "key.pem is missing"},
      {{"--dds-security-dir", dir_as_file}, "permissions.p7s is missing"},
      {{"--dds-security-dir", foreign_cert}, "is not signed by"},
      {{"--dds-security-dir", garbage}, "is not a PEM certificate"},
      {{"--dds-security-dir", huge}, "larger than 1 MiB"},
      {{"--dds-security-dir", other_key}, "key.pem is not the private key of"},
      {{"--dds-security-dir", garbage_key}, "key.pem is not a PEM private key"},
      {{"--dds-security-dir", f.path("certs/api")},
       "identity of 'api' in the role 'api', not of the role worker"},
      // The worker's id is its certificate's: another --id is refused.
      {{"--dds-security-dir", f.path("certs/workers/v")},
       "--id 'w' is not the worker of --dds-security-dir " + f.path("certs/workers/v") +
           ", whose certificate names 'v'"},
  };
  int n = 0;
  for (const auto& [args, named] : cases) {
    std::vector<std::string> all = {"--domain", f.domain, "--id", "w"};
    all.insert(all.end(), args.begin(), args.end());
    const std::string log = "worker-" + std::to_string(n++) + ".log";
    Process p(ACTIVESENSE_WORKER, all, f.path(log));
    EXPECT_EQ(p.wait(30), 2) << named << ": " << f.log(log);
    EXPECT_NE(f.log(log).find(named), std::string::npos) << f.log(log);
  }
  // Each service checks the role its certificate names.
  Process learner(ACTIVESENSE_LEARNER,
                  {"--domain", f.domain, "--state-dir", f.path("state"), "--dds-security-dir",
                   f.path("certs/workers/w")},
                  f.path("learner.log"));
  EXPECT_EQ(learner.wait(30), 2) << f.log("learner.log");
  EXPECT_NE(f.log("learner.log").find("identity of 'w' in the role 'worker', not of the role learner"),
            std::string::npos)
      << f.log("learner.log");
  EXPECT_FALSE(fs::exists(f.path("state/samples.sqlite")));
  Process submit(ACTIVESENSE_CLI,
                 {"submit-dds", f.write("c.json", kConfig), "--domain", f.domain,
                  "--dds-security-dir", f.path("certs/learner")},
                 f.path("submit.log"));
  EXPECT_EQ(submit.wait(30), 2) << f.log("submit.log");
  EXPECT_NE(f.log("submit.log").find("identity of 'learner' in the role 'learner', not of the role api"),
            std::string::npos)
      << f.log("submit.log");
}

}  // namespace
}  // namespace activesense::service_test
