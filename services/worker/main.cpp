// activesense-worker: headless episode runner. Announces itself with heartbeats from a thread of
// its own (so an episode longer than the learner's worker timeout does not make it look dead),
// keeps the latest valid policy of every experiment (TRANSIENT_LOCAL: a late worker has it at
// once), runs the episodes of the work orders addressed to it under exactly the policy version the
// order names (never before it has that policy), and publishes each finished episode whole. An
// evaluation order (task_json: common/evaluation/experiment_evaluation) runs its task's strategy
// under its settings on the task's seeds, seeded as `activesense evaluate` seeds them, and
// publishes each episode's facts only. A bad order, task or policy is logged and skipped. Holds
// nothing durable.
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <exception>
#include <iostream>
#include <map>
#include <mutex>
#include <optional>
#include <sstream>
#include <thread>

#include "config/experiment_config.hpp"
#include "episode/batch.hpp"
#include "episode/episode_wire.hpp"
#include "evaluation/experiment_evaluation.hpp"
#include "heartbeat_thread.hpp"
#include "service_flags.hpp"
#include "wire/messages.hpp"
#include "wire/topics.hpp"

namespace {

using namespace activesense;
using Clock = std::chrono::steady_clock;

constexpr const char* kHelp = R"(usage: activesense-worker [FLAGS]

Runs the episodes the learner orders, with the policy it publishes, and publishes every finished
episode (all its transitions) on DDS; for evaluation orders (tuning and evaluating baselines and
the learned policy) the episodes' outcomes and returns only. Stops cleanly on SIGTERM.

  --id NAME            worker id: 1-128 of [A-Za-z0-9._-], starting with a letter or digit
                       (default: HOSTNAME-PID; with --dds-security-dir the certificate's CN,
                       and a different --id is refused)
  --policy-wait-s S    give up an order whose policy version has not arrived after S s (default 30)
  --heartbeat-interval-s S
                       seconds between heartbeats (default 0.3; keep it well below the learner's
                       --worker-timeout-s)
  --max-episodes N     exit after N episodes (for tests and benchmarks; default: never)
)";

void log(const std::string& id, const std::string& m) {
  std::cerr << "activesense-worker[" << id << "]: " << m << '\n';
}

struct KnownPolicy {
  std::int64_t version = -1;
  std::unique_ptr<SensingPolicy> policy;   // never null once version >= 0
  std::optional<LinearPolicyData> linear;  // its basis and weights (none for version 0)
};

// The policy an evaluation task runs: "learned" is the experiment's policy at the order's
// version acting greedily (the policy file's ε = 0, as `activesense evaluate` runs it), anything
// else a fileless strategy under the task's settings.
Result<std::unique_ptr<SensingPolicy>> task_policy(const EvaluationTask& t,
                                                   const ExperimentConfig& config,
                                                   const KnownPolicy* known) {
  using R = Result<std::unique_ptr<SensingPolicy>>;
  if (t.strategy != kLearnedStrategy) return make_policy_from_spec(t.strategy, config);
  if (!known || !known->linear) return R::failure("strategy learned needs a learned policy");
  LinearPolicyData greedy = *known->linear;
  greedy.epsilon = 0.0;
  return R(make_linear_policy(std::move(greedy)));
}

int run_worker(const std::vector<std::string>& args) {
  const std::set<std::string> with_value = {"id", "policy-wait-s", "heartbeat-interval-s",
                                            "max-episodes"};
  auto flags = service::parse_service_flags(args, with_value, {});
  const auto fail = [](const std::string& m) {
    std::cerr << "activesense-worker: " << m << '\n';
    return 2;
  };
  if (!flags) return fail(flags.error());
  if (flags->has("help")) {
    std::cout << kHelp << service::kDomainFlagsHelp << "  --help               this text\n";
    return 0;
  }
  auto domain = service::domain_options(flags.value(), "worker");
  if (!domain) return fail(domain.error());
  // In the secure mode the certificate names the worker (its CN): the learner knows a sample's
  // sender by the partition its identity is granted, so the id is the certificate's.
  std::optional<std::string> certified;
  if (domain->security.enabled()) {
    auto cn = dds::identity_name(domain->security.dir);
    if (!cn) return fail("--dds-security-dir: " + cn.error());
    certified = cn.value();
    if (auto given = flags->get("id"); given && *given != *certified)
      return fail("--id '" + *given + "' is not the worker of --dds-security-dir " +
                  domain->security.dir + ", whose certificate names '" + *certified +
                  "' (give that id, or no --id)");
  }
  char host[256] = "host";
  gethostname(host, sizeof host - 1);
  const std::string id = flags->get("id").value_or(
      certified.value_or(std::string(host) + "-" + std::to_string(getpid())));
  if (Status s = wire::check_process_id(id, "--id"); !s)
    return fail(s.error() + (flags->get("id") ? ""
                             : certified      ? " (the certificate's CN)"
                                              : " (the default, HOSTNAME-PID; give --id)"));
  double policy_wait_s = 30.0;
  if (Status s = cli::read_number<double>(flags.value(), "policy-wait-s", policy_wait_s, 0.01, 1e6);
      !s)
    return fail(s.error());
  double heartbeat_s = 0.3;
  if (Status s =
          cli::read_number<double>(flags.value(), "heartbeat-interval-s", heartbeat_s, 0.01, 60.0);
      !s)
    return fail(s.error());
  long max_episodes = -1;
  if (Status s = cli::read_number<long>(flags.value(), "max-episodes", max_episodes, 1, 1L << 40);
      !s)
    return fail(s.error());
  service::install_stop_handlers();
  // Cyclone's log (and with DDS Security its refusals) as the service's.
  service::DdsLog dds_log("activesense-worker[" + id + "]");

  auto participant = dds::Participant::create(domain.value());
  if (!participant) return fail(participant.error());
  auto& P = *participant.value();
  auto policies_in = dds::open_reader<activesense_msg_Policy>(P);
  auto orders_in = dds::open_reader<activesense_msg_WorkOrder>(P, {}, wire::worker_partition(id));
  // Its episodes and heartbeats in its own partition: in the secure mode the only one it may
  // write, so the learner knows who sent them.
  auto episodes_out =
      dds::open_writer<activesense_msg_EpisodeResult>(P, wire::worker_partition(id));
  auto beats_out = dds::open_writer<activesense_msg_Heartbeat>(P, wire::worker_partition(id));
  for (const std::string* err :
       {policies_in ? nullptr : &policies_in.error(), orders_in ? nullptr : &orders_in.error(),
        episodes_out ? nullptr : &episodes_out.error(), beats_out ? nullptr : &beats_out.error()})
    if (err) return fail(*err);

  auto waitset = dds::WaitSet::create(P);
  if (!waitset) return fail(waitset.error());
  for (dds_entity_t r : {policies_in->get(), orders_in->get()})
    if (Status s = waitset->attach(r); !s) return fail(s.error());

  std::map<std::string, KnownPolicy> policies;
  std::map<std::string, std::pair<std::string, ExperimentConfig>> configs;  // id -> (json, parsed)
  std::deque<wire::WorkOrder> orders;
  // The highest order id seen per experiment. Per experiment, not overall: learners sharing this
  // worker number their orders each on its own clock, so an order of one learner may arrive after
  // a higher-numbered one of another; skipped, it would wait out its lease (measured across
  // network namespaces: a 60 s stall of one of two experiments, 10 s with --lease-s 10).
  std::map<std::string, std::uint64_t> last_order_of;
  std::atomic<std::uint64_t> episodes_done{0};
  const auto poll = [&]() {
    policies_in->take([&](const activesense_msg_Policy& m) {
      auto p = wire::decode_policy(m);
      if (!p) return log(id, "ignored a policy: " + p.error());
      KnownPolicy& k = policies[p->experiment.str()];
      if (p->version <= k.version) return;
      k.version = p->version;
      k.policy = wire::make_sensing_policy(p.value());
      k.linear = p->linear;
    });
    // A take hands out samples instance by instance (an instance per experiment), not in the
    // order they were written: sorted by order id before the filter of seen ids, or an order of
    // one experiment would hide the earlier ones of another.
    std::vector<wire::WorkOrder> taken;
    orders_in->take([&](const activesense_msg_WorkOrder& m) {
      auto o = wire::decode_work_order(m);
      if (!o) return log(id, "skipped an order: " + o.error());
      if (o->worker_id == id) taken.push_back(std::move(o.value()));
    });
    std::sort(taken.begin(), taken.end(),
              [](const auto& a, const auto& b) { return a.order_id < b.order_id; });
    for (auto& o : taken) {
      std::uint64_t& last = last_order_of[o.experiment.str()];
      if (o.order_id <= last) continue;  // seen (reliable delivery may repeat)
      last = o.order_id;
      orders.push_back(std::move(o));
    }
  };
  // The configuration of an order (parsed once per experiment and text), or why not.
  const auto config_of = [&](const wire::WorkOrder& o) -> Result<const ExperimentConfig*> {
    auto& cfg = configs[o.experiment.str()];
    if (cfg.first != o.config_json) {
      const auto j = nlohmann::json::parse(o.config_json, nullptr, false);
      auto c =
          j.is_discarded() ? Result<ExperimentConfig>::failure("not JSON") : config_from_json(j);
      if (!c) {
        configs.erase(o.experiment.str());
        return c.error_value();
      }
      cfg = {o.config_json, std::move(c.value())};
    }
    return &cfg.second;
  };

  log(id, "started on DDS domain " + std::to_string(domain->domain_id) + " (" +
              dds::network_text(domain.value()) + ")");
  service::HeartbeatThread heartbeats(beats_out.value(), id, wire::Role::kWorker, heartbeat_s,
                                      episodes_done, [&id](const std::string& m) { log(id, m); });
  wire::EpisodeMessage message;
  // Time spent with no order in hand: the share of a worker the learner's hand-out wastes.
  Clock::duration idle{};
  while (!service::stop_requested().load()) {
    poll();
    if (orders.empty()) {
      const auto t0 = Clock::now();
      waitset->wait(0.05);  // until an order or a policy arrives
      if (episodes_done > 0) idle += Clock::now() - t0;
      continue;
    }
    const wire::WorkOrder o = std::move(orders.front());
    orders.pop_front();
    const std::string order_name =
        "order " + std::to_string(o.order_id) + " of '" + o.experiment.str() + "'";
    try {
      auto cfg = config_of(o);
      if (!cfg) {
        log(id, "skipped " + order_name + ": bad configuration: " + cfg.error());
        continue;
      }
      // Act only under the policy version the order names.
      const auto wait_until = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                                 std::chrono::duration<double>(policy_wait_s));
      const auto known = [&]() -> const KnownPolicy* {
        const auto it = policies.find(o.experiment.str());
        return it == policies.end() ? nullptr : &it->second;
      };
      while ((!known() || known()->version < o.policy_version) && Clock::now() < wait_until &&
             !service::stop_requested().load()) {
        poll();
        waitset->wait(0.02);
      }
      const KnownPolicy* k = known();
      if (!k || k->version != o.policy_version || !k->policy) {
        log(id, "skipped " + order_name + ": it needs policy version " +
                    std::to_string(o.policy_version) + ", have " +
                    (k ? std::to_string(k->version) : std::string("none")));
        continue;
      }
      // A training order runs the policy it names on the experiment's seeds; an evaluation
      // order its task's strategy and settings on the task's seeds, published as facts only.
      ExperimentConfig config = *cfg.value();
      std::optional<EvaluationTask> task;
      std::unique_ptr<SensingPolicy> policy;
      if (!o.task_json.empty()) {
        auto t = task_from_json(o.task_json);
        if (!t) {
          log(id, "skipped " + order_name + ": " + t.error());
          continue;
        }
        if (Status applied = apply_tuned(config, t->settings); !applied) {
          log(id, "skipped " + order_name + ": task_json: settings: " + applied.error());
          continue;
        }
        auto p = task_policy(t.value(), config, k);
        if (!p) {
          log(id, "skipped " + order_name + ": " + p.error());
          continue;
        }
        task = std::move(t.value());
        policy = std::move(p.value());
      }
      const SensingPolicy& acting = policy ? *policy : *k->policy;
      for (std::uint64_t index : o.episode_indices) {
        if (service::stop_requested().load()) break;
        auto own = acting.clone();
        auto run =
            run_episode(config.episode, *own, episode_seed(task ? task->seed : config.seed, index));
        if (!run) {
          // Only an impossible start placement fails an episode, and validation refuses those.
          log(id, "skipped the rest of " + order_name + ": " + run.error());
          break;
        }
        EpisodeResult& e = run.value();
        if (task) {
          e.states.clear();  // an evaluation needs only the facts
          e.actions.clear();
          e.rewards.clear();
        }
        encode_episode({o.experiment.str(), index, id, o.policy_version, task ? task->task : 0}, e,
                       message);
        if (Status s = episodes_out->write(message.msg); !s) log(id, s.error());
        const auto done = ++episodes_done;
        if (max_episodes > 0 && static_cast<long>(done) >= max_episodes) {
          if (Status s = episodes_out->wait_for_acks(5.0); !s) log(id, s.error());
          log(id, "done after " + std::to_string(done) + " episodes");
          return 0;
        }
      }
    } catch (const std::exception& e) {
      // Nothing an order holds may stop the worker: the next order may be good.
      log(id, "skipped the rest of " + order_name + ": " + e.what());
    }
    episodes_out->flush();  // the order's episodes leave together
  }
  if (Status s = episodes_out->wait_for_acks(2.0); !s) log(id, s.error());
  std::ostringstream idle_s;
  idle_s << std::chrono::duration<double>(idle).count();
  log(id, "stopping after " + std::to_string(episodes_done.load()) + " episodes; " + idle_s.str() +
              " s without an order since the first episode");
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run_worker(std::vector<std::string>(argv + 1, argv + argc));
  } catch (const std::exception& e) {
    std::cerr << "activesense-worker: " << e.what() << '\n';
    return 1;
  }
}
