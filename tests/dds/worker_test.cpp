// activesense-worker as a real process on loopback (DDS domains 140, 143, 145 and 178, used by no
// other test), fed by this test as a learner would feed it: bad orders (hostile ids, undecodable or
// invalid configurations, version -1, a version it has no policy for, no episodes) and garbage
// policies are logged and skipped, and the same process then serves good orders under the random
// and a linear policy. Its heartbeats keep coming while a long episode runs. Bad flags exit 2.
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "episode/batch.hpp"
#include "evaluation/experiment_evaluation.hpp"
#include "support/child_process.hpp"
#include "support/eventually.hpp"
#include "wire/messages.hpp"
#include "wire/topics.hpp"

extern char** environ;

namespace activesense {
namespace {

using Clock = std::chrono::steady_clock;
namespace fs = std::filesystem;
// A domain per test: ctest runs them side by side, and one's episodes must not reach another.
constexpr std::uint32_t kDomain = 140, kSlowDomain = 143, kEvaluationDomain = 178,
                        kTwoExperimentsDomain = 145;

// The worker binary as a child process with its stderr in a log file; killed if still running,
// its log removed.
class Worker : public testing_support::ChildProcess {
 public:
  Worker(const std::vector<std::string>& args, const std::string& log)
      : ChildProcess(ACTIVESENSE_WORKER, args, log) {}
  // The base then kills the worker if it still runs (an unlinked log is harmless to it).
  ~Worker() {
    std::error_code ec;
    fs::remove(log_path(), ec);  // a failing assertion has printed it already
  }
};

constexpr testing_support::Eventually eventually{30, std::chrono::milliseconds(5)};

std::string log_path(const std::string& name) {
  return (fs::path(testing::TempDir()) /
          ("worker-" + name + "-" + std::to_string(getpid()) + ".log"))
      .string();
}

wire::ExperimentId id(const char* s) { return wire::ExperimentId::parse(s).value(); }

// This test's side of the domain: what a learner has.
struct FakeLearner {
  std::unique_ptr<dds::Participant> p;
  dds::Writer<activesense_msg_WorkOrder> orders;
  dds::Writer<activesense_msg_Policy> policies;
  dds::Reader<activesense_msg_EpisodeResult> episodes;
  dds::Reader<activesense_msg_Heartbeat> beats;
  std::uint64_t next_order = 1;

  static std::unique_ptr<FakeLearner> create(const std::string& worker, std::uint32_t domain) {
    dds::DomainOptions o;
    o.domain_id = domain;
    auto p = dds::Participant::create(o);
    EXPECT_TRUE(p) << p.error();
    if (!p) return nullptr;
    auto orders =
        dds::open_writer<activesense_msg_WorkOrder>(*p.value(), wire::worker_partition(worker));
    auto policies = dds::open_writer<activesense_msg_Policy>(*p.value());
    // As a learner reads them: from every worker's partition.
    auto episodes =
        dds::open_reader<activesense_msg_EpisodeResult>(*p.value(), {}, wire::kWorkerPartitions);
    auto beats =
        dds::open_reader<activesense_msg_Heartbeat>(*p.value(), {}, wire::kWorkerPartitions);
    EXPECT_TRUE(orders && policies && episodes && beats);
    if (!(orders && policies && episodes && beats)) return nullptr;
    return std::unique_ptr<FakeLearner>(new FakeLearner{
        std::move(p.value()), std::move(orders.value()), std::move(policies.value()),
        std::move(episodes.value()), std::move(beats.value())});
  }
  void order(wire::WorkOrder o) {
    o.order_id = next_order++;
    ASSERT_TRUE(orders.write(wire::to_message(o)));
  }
  void policy(const wire::Policy& pol) {  // written at once: pol may be a temporary
    wire::PolicyScratch scratch;
    ASSERT_TRUE(policies.write(wire::to_message(pol, scratch)));
  }
};

constexpr const char* kConfig = R"({"name": "exp", "seed": 9})";

LinearPolicyData always_own_goal() {
  LinearPolicyData d;
  d.weights.assign(d.basis.size(), 0.0);
  // The constant feature of every interval block of own_goal: its Q is 1, every other action's 0.
  const int action = index_of(SensingAction::kLookAtOwnGoal);
  for (int k = 0; k < d.basis.interval_count(); ++k)
    d.weights[(action * d.basis.interval_count() + k) * d.basis.block_size() + 5] = 1.0;
  return d;
}

TEST(Worker, SkipsBadOrdersAndGarbagePoliciesAndStillServesGoodOrders) {
  const std::string log = log_path("bad-orders");
  Worker worker({"--domain", std::to_string(kDomain), "--id", "w1", "--policy-wait-s", "2",
                 "--heartbeat-interval-s", "0.05"},
                log);
  auto L = FakeLearner::create("w1", kDomain);
  ASSERT_TRUE(L);
  ASSERT_TRUE(eventually([&] {
    return L->orders.matched_readers() > 0 && L->policies.matched_readers() > 0;
  })) << worker.log();

  // Garbage policies, each under an experiment of its own (a policy topic keeps the last per
  // experiment). Raw messages: the wire's encoder would not make them.
  LinearPolicyData d = always_own_goal();
  {
    wire::PolicyScratch scratch;
    const wire::Policy g1{id("g1"), 3, d}, g2{id("g2"), 4, d}, g3{id("g3"), 1, d},
        g4{id("g4"), 1, d};
    auto m = wire::to_message(g1, scratch);
    std::vector<double> nan_weights = d.weights;
    nan_weights[7] = std::numeric_limits<double>::quiet_NaN();
    m.weights = dds::borrow_sequence<dds_sequence_double>(nan_weights);
    ASSERT_TRUE(L->policies.write(m));
    m = wire::to_message(g2, scratch);
    m.basis.held_block = true;  // the id and the weights say otherwise
    ASSERT_TRUE(L->policies.write(m));
    m = wire::to_message(g3, scratch);
    m.version = -1;
    ASSERT_TRUE(L->policies.write(m));
    m = wire::to_message(g4, scratch);
    m.experiment_id = dds::borrow_string("../../etc");
    ASSERT_TRUE(L->policies.write(m));
  }
  // Bad orders, in order; none may stop the worker.
  {
    const wire::WorkOrder o{id("exp"), "w1", 0, 0, kConfig, {0}},
        none{id("exp"), "w1", 0, 0, kConfig, {}};
    auto m = wire::to_message(o);
    m.order_id = L->next_order++;
    m.experiment_id = dds::borrow_string("../x");
    ASSERT_TRUE(L->orders.write(m));
    m = wire::to_message(o);
    m.order_id = L->next_order++;
    m.policy_version = -1;  // the order that once dereferenced a null policy
    ASSERT_TRUE(L->orders.write(m));
    m = wire::to_message(none);
    m.order_id = L->next_order++;
    ASSERT_TRUE(L->orders.write(m));
  }
  L->order({id("exp"), "w1", 0, 0, "this is not JSON", {0}});
  L->order({id("exp"), "w1", 0, 0, R"({"training": {"episodes_per_batch": 0}})", {0}});
  L->order({id("exp"), "w1", 0, 0, R"({"name": 5})", {0}});
  L->order({id("g1"), "w1", 0, 3, kConfig, {0}});       // its only policy was refused: none
  L->order({id("nothing"), "w1", 0, 5, kConfig, {0}});  // no policy of that experiment at all
  L->order({id("exp"), "w2", 0, 0, kConfig, {0}});      // not this worker's

  // Then good work: version 0 (random), then version 1 (linear, with its whole basis).
  L->policy({id("exp"), 0, std::nullopt});
  L->order({id("exp"), "w1", 0, 0, kConfig, {3, 4}});
  std::map<std::uint64_t, std::int64_t> got;  // index -> policy version
  const auto take = [&] {
    L->episodes.take([&](const activesense_msg_EpisodeResult& m) {
      auto v = wire::decode_episode(m);
      ASSERT_TRUE(v) << v.error();
      EXPECT_EQ(v->facts.experiment_id, "exp");
      EXPECT_EQ(v->facts.worker_id, "w1");
      EXPECT_EQ(v->facts.seed, episode_seed(9, v->facts.episode_index));
      got[v->facts.episode_index] = v->facts.policy_version;
    });
    return got.size();
  };
  ASSERT_TRUE(eventually([&] { return take() >= 2; })) << worker.log();
  L->policy({id("exp"), 1, d});
  L->order({id("exp"), "w1", 0, 1, kConfig, {5}});
  ASSERT_TRUE(eventually([&] { return take() >= 3; })) << worker.log();
  EXPECT_EQ(got, (std::map<std::uint64_t, std::int64_t>{{3, 0}, {4, 0}, {5, 1}}));
  EXPECT_TRUE(worker.running());

  const std::string text = worker.log();
  for (const char* expected :
       {"ignored a policy: Policy: weights[7] is not finite",
        "ignored a policy: Policy: basis.id 'kwok-fox-2004' does not match its flags",
        "ignored a policy: Policy: version must be >= 0",
        "ignored a policy: Policy: experiment_id must start with",
        "skipped an order: WorkOrder: experiment_id must start with",
        "skipped an order: WorkOrder: policy_version must be >= 0, got -1",
        "skipped an order: WorkOrder: episode_indices is empty", "bad configuration: not JSON",
        "bad configuration: training.episodes_per_batch", "bad configuration: name",
        "of 'g1': it needs policy version 3, have none",
        "of 'nothing': it needs policy version 5, have none"})
    EXPECT_NE(text.find(expected), std::string::npos) << "missing '" << expected << "' in\n"
                                                      << text;
  EXPECT_EQ(text.find("w2"), std::string::npos) << text;  // another worker's order: silently not
  worker.terminate();
  EXPECT_EQ(worker.wait(20), 0) << worker.log();
}

TEST(Worker, RunsEvaluationTasksAsEvaluateDoesAndSkipsBadOnes) {
  const std::string log = log_path("evaluation");
  Worker worker(
      {"--domain", std::to_string(kEvaluationDomain), "--id", "ev", "--policy-wait-s", "2"}, log);
  auto L = FakeLearner::create("ev", kEvaluationDomain);
  ASSERT_TRUE(L);
  ASSERT_TRUE(eventually([&] {
    return L->orders.matched_readers() > 0 && L->policies.matched_readers() > 0;
  })) << worker.log();
  const char* config = R"({"name": "exp", "seed": 9, "episode": {"time_limit_s": 20}})";
  const LinearPolicyData learned = always_own_goal();
  L->policy({id("exp"), 2, learned});
  L->policy({id("zero"), 0, std::nullopt});
  const auto task = [](const std::string& rest) {
    return R"({"task": 3, "seed": 77, "protocol": "random", )" + rest + "}";
  };
  // Bad tasks: each logged and skipped; the worker goes on.
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"not JSON", "task_json: not a JSON object"},
      {task(R"("strategy": "../../etc/passwd.json", "settings": {})"),
       "task_json: strategy must be learned"},
      {task(R"("strategy": "ball", "settings": {}, "colour": 1)"), "task_json: unknown key colour"},
      {R"({"task": 0, "strategy": "ball", "settings": {}, "seed": 1, "protocol": "random"})",
       "task_json: task must be a whole number"},
      {R"({"task": 3, "strategy": "ball", "settings": {}, "seed": 1, "protocol": "robot"})",
       "task_json: protocol must be random"},
      {task(R"("strategy": "pointing", "settings": {"pointing":
            {"goal_bearing_entropy_threshold": -1}})"),
       "task_json: settings: pointing.goal_bearing_entropy_threshold must be between 0 and 100"},
      {task(R"("strategy": "pointing", "settings": {"seed": "x"})"),
       "task_json: settings: seed must be a non-negative integer"},
      {task(R"("strategy": "pointing", "settings": 5)"), "task_json: settings must be an object"},
  };
  for (const auto& [text, message] : bad) {
    wire::WorkOrder o{id("exp"), "ev", 0, 2, config, {0}};
    o.task_json = text;
    L->order(o);
  }
  {
    wire::WorkOrder o{id("zero"), "ev", 0, 0, config, {0}};
    o.task_json = task(R"("strategy": "learned", "settings": {})");
    L->order(o);  // the random policy of version 0 is no learned policy
  }
  // Good tasks: a tuned baseline and the learned policy (acting greedily).
  const nlohmann::json settings = {{"pointing", {{"goal_bearing_entropy_threshold", 0.5}}}};
  {
    wire::WorkOrder o{id("exp"), "ev", 0, 2, config, {0, 1}};
    o.task_json = task_to_json({3, "pointing", settings, 77});
    L->order(o);
    o.episode_indices = {1};
    o.task_json = task_to_json({4, "learned", nlohmann::json::object(), 78});
    L->order(o);
  }
  std::map<std::pair<std::uint32_t, std::uint64_t>, wire::EpisodeFacts> got;
  std::vector<std::string> ids;  // the facts' strings live in the sample: kept apart
  const auto take = [&] {
    L->episodes.take([&](const activesense_msg_EpisodeResult& m) {
      auto v = wire::decode_episode(m);
      ASSERT_TRUE(v) << v.error();
      EXPECT_EQ(v->transitions(), 0u) << "an evaluation episode carries its facts only";
      EXPECT_TRUE(v->states.empty());
      EXPECT_EQ(v->facts.policy_version, 2);
      wire::EpisodeFacts f = v->facts;
      f.experiment_id = f.worker_id = {};
      got[{f.task, f.episode_index}] = f;
    });
    return got.size();
  };
  ASSERT_TRUE(eventually([&] { return take() >= 3; }, 120)) << worker.log();
  EXPECT_EQ(got.size(), 3u);
  // Each equal to the episode `activesense evaluate --seed` runs in process, to the bit.
  ExperimentConfig c = config_from_json(nlohmann::json::parse(config)).value();
  ExperimentConfig tuned = c;
  ASSERT_TRUE(apply_tuned(tuned, settings));
  auto pointing = make_policy_from_spec("pointing", tuned).value();
  LinearPolicyData greedy = learned;
  greedy.epsilon = 0.0;
  auto linear = make_linear_policy(greedy);
  const std::vector<std::tuple<std::uint32_t, std::uint64_t, const SensingPolicy*, std::uint64_t,
                               const ExperimentConfig*>>
      expected = {{3, 0, pointing.get(), 77, &tuned},
                  {3, 1, pointing.get(), 77, &tuned},
                  {4, 1, linear.get(), 78, &c}};
  for (const auto& [t, index, policy, seed, cfg] : expected) {
    auto runs = run_episodes(cfg->episode, *policy, seed, index, 1, 1);
    ASSERT_TRUE(runs) << runs.error();
    const EpisodeResult& e = runs.value()[0];
    ASSERT_TRUE(got.count({t, index})) << "task " << t << " episode " << index;
    const wire::EpisodeFacts& f = got[{t, index}];
    EXPECT_EQ(f.seed, episode_seed(seed, index));
    EXPECT_EQ(f.total_return, e.total_return) << "task " << t << " episode " << index;
    EXPECT_EQ(f.duration_s, e.duration_s);
    EXPECT_EQ(f.outcome, static_cast<std::uint8_t>(e.outcome));
  }
  const std::string text = worker.log();
  for (const auto& [order, message] : bad)
    EXPECT_NE(text.find(message), std::string::npos) << "missing '" << message << "' in\n" << text;
  EXPECT_NE(text.find("strategy learned needs a learned policy"), std::string::npos) << text;
  EXPECT_TRUE(worker.running());
}

TEST(Worker, HeartbeatsKeepComingWhileALongEpisodeRuns) {
  const std::string log = log_path("long-episode");
  Worker worker(
      {"--domain", std::to_string(kSlowDomain), "--id", "slow", "--heartbeat-interval-s", "0.02"},
      log);
  auto L = FakeLearner::create("slow", kSlowDomain);
  ASSERT_TRUE(L);
  ASSERT_TRUE(eventually([&] { return L->orders.matched_readers() > 0; })) << worker.log();
  // A hundred times the particles: one episode takes far longer than many heartbeat intervals.
  L->policy({id("long"), 1, always_own_goal()});
  ASSERT_TRUE(eventually([&] {
    int n = 0;
    L->beats.take([&](const activesense_msg_Heartbeat&) { ++n; });
    return n > 0;
  })) << worker.log();
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // the policy is in
  L->order({id("long"),
            "slow",
            0,
            1,
            R"({"seed": 2, "filter": {"particle_count": 20000}, "episode": {"time_limit_s": 5}})",
            {0}});
  int beats_in_episode = 0;
  bool arrived = false;
  std::uint64_t last_sequence = 0;
  ASSERT_TRUE(eventually(
      [&] {
        L->beats.take([&](const activesense_msg_Heartbeat& m) {
          auto h = wire::decode_heartbeat(m);
          ASSERT_TRUE(h) << h.error();
          EXPECT_EQ(h->process_id, "slow");
          EXPECT_GT(h->sequence_number, last_sequence);
          last_sequence = h->sequence_number;
          if (!arrived && h->episodes_done == 0) ++beats_in_episode;
        });
        L->episodes.take([&](const activesense_msg_EpisodeResult&) { arrived = true; });
        return arrived;
      },
      120))
      << worker.log();
  // Between the order and its episode the worker beat many times (it used to beat only between
  // episodes); the bound is loose, not a speed requirement.
  EXPECT_GE(beats_in_episode, 3) << worker.log();
  EXPECT_TRUE(worker.running());
}

// Two learners share the worker: the second's order has the lower id and comes later. It runs (a
// worker that kept one highest id for all learners skipped it until its lease ran out), and a
// repeated order still does not run twice.
TEST(Worker, ALowerOrderIdOfAnotherExperimentStillRuns) {
  const std::string log = log_path("two-learners");
  Worker worker(
      {"--domain", std::to_string(kTwoExperimentsDomain), "--id", "w1", "--policy-wait-s", "5"},
      log);
  auto L = FakeLearner::create("w1", kTwoExperimentsDomain);
  ASSERT_TRUE(L);
  ASSERT_TRUE(eventually([&] {
    return L->orders.matched_readers() > 0 && L->policies.matched_readers() > 0;
  })) << worker.log();
  L->policy({id("first"), 0, std::nullopt});
  L->policy({id("second"), 0, std::nullopt});
  std::vector<std::pair<std::string, std::uint64_t>> got;
  const auto take = [&] {
    L->episodes.take([&](const activesense_msg_EpisodeResult& m) {
      auto v = wire::decode_episode(m);
      ASSERT_TRUE(v) << v.error();
      got.emplace_back(v->facts.experiment_id, v->facts.episode_index);
    });
    return got.size();
  };
  const wire::WorkOrder first{id("first"), "w1", 0, 0, kConfig, {1}};
  const wire::WorkOrder second{id("second"), "w1", 0, 0, kConfig, {2}};
  auto m = wire::to_message(first);
  m.order_id = 1000;
  ASSERT_TRUE(L->orders.write(m));
  ASSERT_TRUE(eventually([&] { return take() >= 1; })) << worker.log();
  ASSERT_TRUE(L->orders.write(m));  // a repeat: not run again
  auto n = wire::to_message(second);
  n.order_id = 10;
  ASSERT_TRUE(L->orders.write(n));
  ASSERT_TRUE(eventually([&] { return take() >= 2; }, 20)) << worker.log();
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // room for a wrong third
  take();
  using P = std::pair<std::string, std::uint64_t>;
  EXPECT_EQ(got, (std::vector<P>{{"first", 1}, {"second", 2}})) << worker.log();
  worker.terminate();
  EXPECT_EQ(worker.wait(20), 0) << worker.log();
}

TEST(Worker, BadFlagsExitTwoWithAMessage) {
  struct Case {
    std::vector<std::string> args;
    const char* named;
  };
  const std::vector<Case> cases = {
      {{"--id", "../w"}, "--id must start with"},
      {{"--id", ""}, "--id must not be empty"},
      {{"--id", "a/b"}, "--id may hold only"},
      {{"--id", std::string(129, 'w')}, "--id must be at most 128"},
      {{"--heartbeat-interval-s", "0"}, "--heartbeat-interval-s must be a number between 0.01"},
      {{"--heartbeat-interval-s", "x"}, "--heartbeat-interval-s must be a number"},
      {{"--heartbeat-interval-s", "nan"}, "--heartbeat-interval-s must be a number"},
      {{"--heartbeat-interval-s", "inf"}, "--heartbeat-interval-s must be a number"},
      {{"--policy-wait-s", "-1"}, "--policy-wait-s must be a number between"},
      {{"--max-episodes", "0"}, "--max-episodes must be a number between 1"},
      {{"--colour", "red"}, "unknown flag --colour"},
  };
  for (const auto& c : cases) {
    const std::string log = log_path("flags");
    std::vector<std::string> args = {"--domain", std::to_string(kDomain)};
    args.insert(args.end(), c.args.begin(), c.args.end());
    Worker w(args, log);
    EXPECT_EQ(w.wait(20), 2) << c.named << "\n" << w.log();
    EXPECT_NE(w.log().find(c.named), std::string::npos) << w.log();
  }
}

}  // namespace
}  // namespace activesense
