// activesense-learner: see learner.hpp. Flags, logging to stderr, clean shutdown on SIGTERM. Exit 2
// for bad flags or experiment files (the message names the flag, file and field), 1 for a failure
// while running; no exception leaves main (one that would is reported, exit 2).
#include <iostream>
#include <sstream>
#include <thread>

#include "learner.hpp"
#include "service_flags.hpp"

namespace {

constexpr const char* kHelp = R"(usage: activesense-learner [FLAGS]

Claims experiments published on DDS (activesense submit-dds, or --experiment), hands their
episodes to the live workers, stores every episode in STATE_DIR/samples.sqlite, runs LSPI after
each batch and publishes the next policy, batch reports and statuses. Restarted with the same
state directory it resumes every running experiment from its store.

  --state-dir DIR        where the store and per-experiment files live (default learner-state)
  --experiment LIST      comma-separated experiment configuration files to run (id: their "name")
  --id NAME              this learner's id: in heartbeats, and the claims it runs (default
                         learner; letters, digits, '.', '_', '-', at most 128)
  --lease-s S            re-issue an order not finished within S seconds (default 60)
  --worker-timeout-s S   a worker without a heartbeat for S seconds is gone (default 3)
  --episodes-per-order N episodes in one work order (default 2)
  --status-interval-s S  progress statuses inside a batch at most every S seconds (default 0.5)
  --solver-threads T     LSPI threads (default: all cores); weights do not depend on T
  --republish-interval-s S  republish what the API has not acknowledged every S seconds
                         (default 2; experiments claimed by this learner's id only)
  --exit-when-done       exit once every experiment has ended (and what it claimed by id is
                         acknowledged)
  --accept-unordered-samples
                         benchmarks only (bench_ingest publishes without orders): an episode
                         needs no order naming its worker, index and policy version (a sample
                         must still name the worker whose partition it came in). Any
                         participant may then fill any experiment's batch: never on a shared
                         cluster
)";

}  // namespace

int run_learner(int argc, char** argv) {
  using namespace activesense;
  std::vector<std::string> args(argv + 1, argv + argc);
  const std::set<std::string> with_value = {
      "state-dir",      "experiment",        "id",
      "lease-s",        "worker-timeout-s",  "episodes-per-order",
      "solver-threads", "status-interval-s", "republish-interval-s"};
  auto flags = service::parse_service_flags(args, with_value, {"exit-when-done", "accept-unordered-samples"});
  const auto fail = [](const std::string& m) {
    std::cerr << "activesense-learner: " << m << '\n';
    return 2;
  };
  if (!flags) return fail(flags.error());
  if (flags->has("help")) {
    std::cout << kHelp << service::kDomainFlagsHelp << "  --help                 this text\n";
    return 0;
  }
  learner::Options o;
  auto domain = service::domain_options(flags.value(), "learner");
  if (!domain) return fail(domain.error());
  o.domain = domain.value();
  o.state_dir = flags->get("state-dir").value_or(o.state_dir);
  o.learner_id = flags->get("id").value_or(o.learner_id);
  // It becomes a claim's name on DDS and in every status and report.
  if (Status s = wire::check_process_id(o.learner_id, "--id"); !s) return fail(s.error());
  o.solver_threads = cli::default_threads();
  struct D {
    const char* name;
    double* field;
  };
  for (const D& d : {D{"lease-s", &o.lease_s}, D{"worker-timeout-s", &o.worker_timeout_s},
                     D{"status-interval-s", &o.status_interval_s},
                     D{"republish-interval-s", &o.republish_interval_s}})
    if (auto v = flags->get(d.name)) {
      auto n = cli::parse_number<double>(d.name, *v, 0.001, 1e6);
      if (!n) return fail(n.error());
      *d.field = n.value();
    }
  if (Status s = cli::read_number<int>(flags.value(), "episodes-per-order", o.episodes_per_order, 1,
                                       100000);
      !s)
    return fail(s.error());
  if (Status s = cli::read_number<int>(flags.value(), "solver-threads", o.solver_threads, 1, 1024);
      !s)
    return fail(s.error());
  if (auto v = flags->get("experiment")) {
    std::stringstream in(*v);
    for (std::string p; std::getline(in, p, ',');)
      if (!p.empty()) o.experiment_files.push_back(p);
  }
  o.require_orders = !flags->has("accept-unordered-samples");
  service::install_stop_handlers();
  // Cyclone's log (and with DDS Security its refusals) as the service's.
  service::DdsLog dds_log("activesense-learner");
  auto l = learner::Learner::create(o);
  if (!l) return fail(l.error());
  const Status s = l.value()->run(service::stop_requested(), flags->has("exit-when-done"));
  if (!s) {
    std::cerr << "activesense-learner: " << s.error() << '\n';
    return 1;
  }
  return 0;
}

int main(int argc, char** argv) {
  // Errors are values throughout; this is the last guard, so that nothing ends in an abort.
  try {
    return run_learner(argc, argv);
  } catch (const std::exception& e) {
    std::cerr << "activesense-learner: internal error: " << e.what() << '\n';
  } catch (...) {
    std::cerr << "activesense-learner: internal error: an unknown exception\n";
  }
  return 2;
}
