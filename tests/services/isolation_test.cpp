// Experiment and worker isolation against a real activesense-learner on loopback (DDS domain 101,
// no other test's traffic; without security, so anyone may write samples): the test plays two
// workers (w1, w2, each writing in its own partition) that receive real orders for two
// experiments, then, as w1, sends samples the learner never asked w1 for: another experiment's
// index, w2's index, an index no one was ordered (each "unordered": what an honest worker sends
// after a learner restart, counted apart), a future policy version and w2's order under w2's
// name from w1's partition (rejected: no honest worker sends them), an unknown experiment. Every
// seed is right, so only the orders and the partitions can tell. The learner refuses each one
// with the reason in its log and its count, stores none, and an honest worker then runs both
// experiments to the weights of `activesense train`.
#include <cmath>

#include "episode/batch.hpp"
#include "service_harness.hpp"

namespace activesense::service_test {
namespace {

constexpr int kDomain = 101;
std::string config_of(const std::string& name, int seed) {
  return R"({"evaluation": {"enabled": false}, "name": ")" + name + R"(", "seed": )" +
         std::to_string(seed) +
         R"(, "training": {"episodes_per_batch": 4, "max_batches": 2, "max_iterations": 4}})";
}

struct Ordered {
  std::string experiment, worker;
  std::uint64_t index = 0;
  std::int64_t version = 0;
};

TEST(Isolation, SamplesNoOrderOfTheirWorkerAskedForNeverEnterAnExperiment) {
  Fixture f("isolation", kDomain);
  const std::map<std::string, int> seeds = {{"iso-a", 5}, {"iso-b", 6}};
  std::map<std::string, std::vector<double>> expected;
  std::string files;
  for (const auto& [name, seed] : seeds) {
    const std::string c = f.write(name + ".json", config_of(name, seed));
    expected[name] = train_weights(f, c);
    ASSERT_FALSE(expected[name].empty());
    files += (files.empty() ? "" : ",") + c;
  }
  auto learner = f.learner(files, "state", {"--episodes-per-order", "1"});

  std::vector<Ordered> orders;
  {
    dds::DomainOptions o;
    o.domain_id = kDomain;
    auto p = dds::Participant::create(o);
    ASSERT_TRUE(p) << p.error();
    std::map<std::string, dds::Writer<activesense_msg_Heartbeat>> beats;
    for (const char* w : {"w1", "w2"}) {
      auto b = dds::open_writer<activesense_msg_Heartbeat>(*p.value(), wire::worker_partition(w));
      ASSERT_TRUE(b) << b.error();
      beats.emplace(w, std::move(b.value()));
    }
    auto episodes =
        dds::open_writer<activesense_msg_EpisodeResult>(*p.value(), wire::worker_partition("w1"));
    ASSERT_TRUE(episodes);
    std::map<std::string, dds::Reader<activesense_msg_WorkOrder>> inbox;
    for (const char* w : {"w1", "w2"}) {
      auto r = dds::open_reader<activesense_msg_WorkOrder>(*p.value(), {}, wire::worker_partition(w));
      ASSERT_TRUE(r) << r.error();
      inbox.emplace(w, std::move(r.value()));
    }
    // Both play workers until each holds an order of each experiment (two orders in hand each).
    std::uint64_t beat = 0;
    const auto until = Clock::now() + std::chrono::seconds(60);
    std::set<std::pair<std::string, std::string>> held;  // (worker, experiment)
    while (held.size() < 4 && Clock::now() < until) {
      for (const char* w : {"w1", "w2"}) {
        const wire::Heartbeat h{w, wire::Role::kWorker, ++beat, 0};
        ASSERT_TRUE(beats.at(w).write(wire::to_message(h)));
        inbox.at(w).take([&](const activesense_msg_WorkOrder& m) {
          auto d = wire::decode_work_order(m);
          ASSERT_TRUE(d) << d.error();
          for (const auto i : d->episode_indices)
            orders.push_back({d->experiment.str(), d->worker_id, i, d->policy_version});
          held.insert({d->worker_id, d->experiment.str()});
        });
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    ASSERT_EQ(held.size(), 4u) << f.log("learner.log");
    ASSERT_GT(episodes->matched_readers(), 0);

    const auto ordered_to = [&](const std::string& e, std::uint64_t i, const std::string& w) {
      for (const auto& o : orders)
        if (o.experiment == e && o.index == i && o.worker == w) return true;
      return false;
    };
    // Per experiment, samples that must be refused as unordered, and as rejected.
    std::map<std::string, int> hostile, rejected;
    wire::EpisodeMessage m;
    const auto send = [&](const std::string& e, std::uint64_t i, std::int64_t version,
                          const std::string& as = "w1") {
      EpisodeResult r;
      r.seed = episode_seed(static_cast<std::uint64_t>(seeds.count(e) ? seeds.at(e) : 1), i);
      r.states.resize(3);
      r.actions = {SensingAction::kLookAtBall, SensingAction::kLookAtMarker1};
      r.rewards = {-0.05, -5.05};
      r.outcome = Outcome::kLostBall;
      encode_episode({e, i, as, version}, r, m);
      ASSERT_TRUE(episodes->write(m.msg));
    };
    // Every index of batch 0 of each experiment not ordered from w1: another experiment's
    // (w1 holds an order of each, so its index claimed under the other id), w2's, or no one's.
    bool saw_other_worker = false;
    for (const auto& [e, seed] : seeds)
      for (std::uint64_t i = 0; i < 4; ++i)
        if (!ordered_to(e, i, "w1")) {
          saw_other_worker = saw_other_worker || ordered_to(e, i, "w2");
          send(e, i, 0);
          ++hostile[e];
        }
    EXPECT_TRUE(saw_other_worker);  // w2's orders were claimed by w1
    // w1's own order under a policy version that does not exist yet.
    for (const auto& o : orders)
      if (o.worker == "w1") {
        send(o.experiment, o.index, 1);
        ++rejected[o.experiment];
        break;
      }
    // w2's order under w2's name, from w1's partition: the partition names the sender.
    for (const auto& o : orders)
      if (o.worker == "w2" && !ordered_to(o.experiment, o.index, "w1")) {
        send(o.experiment, o.index, 0, "w2");
        ++rejected[o.experiment];
        break;
      }
    send("iso-c", 0, 0);  // no such experiment
    ASSERT_TRUE(episodes->wait_for_acks(10.0));
    for (const auto& [e, seed] : seeds)
      ASSERT_TRUE(wait_status(f, "state", e, [&, e = e](const nlohmann::json& s) {
        return s["unordered_samples"].get<int>() >= hostile[e] &&
               s["rejected_samples"].get<int>() >= rejected[e];
      })) << e << f.log("learner.log");
    for (const auto& [e, seed] : seeds) {
      const auto s = status_of(f, "state", e);
      EXPECT_EQ(s["unordered_samples"], hostile[e]) << e;
      EXPECT_EQ(s["rejected_samples"], rejected[e]) << e;
      EXPECT_EQ(s["episodes_stored"], 0) << e;
      EXPECT_EQ(s["policy_version"], 0) << e;
    }
    EXPECT_EQ(rejected["iso-a"] + rejected["iso-b"], 2);
    const std::string log = f.log("learner.log");
    EXPECT_NE(log.find("the index was ordered from another worker"), std::string::npos) << log;
    EXPECT_NE(log.find("policy version 1 does not exist"), std::string::npos) << log;
    EXPECT_NE(log.find("worker_id 'w2' sent by worker 'w1' (its partition activesense.worker.w1)"),
              std::string::npos)
        << log;
    EXPECT_NE(log.find("unknown experiment 'iso-c'"), std::string::npos) << log;
  }  // w1 and w2 fall silent: their leases end and go to the honest worker

  auto honest = f.worker("honest");
  ASSERT_EQ(learner->wait(180), 0) << f.log("learner.log");
  for (const auto& [e, seed] : seeds) {
    const auto s = status_of(f, "state", e);
    EXPECT_EQ(s["state"], "SUCCEEDED") << e;
    EXPECT_EQ(weights_of(f.path("state/experiments/" + e + "/policy.json")), expected[e]) << e;
    const auto rows = stored_episodes(f.path("state/samples.sqlite"), e);
    expect_every_index_once(rows, 8);
    for (const auto& [index, by] : rows) EXPECT_EQ(by, "honest") << e << " " << index;
  }
}

}  // namespace
}  // namespace activesense::service_test
