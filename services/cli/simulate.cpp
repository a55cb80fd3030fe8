// `activesense simulate`: runs episodes with one sensing policy and prints the paper's Table 1
// columns plus lost balls, time limits and the mean return.
#include <fstream>
#include <iomanip>
#include <iostream>
#include <memory>
#include <sstream>
#include <thread>

#include "commands.hpp"
#include "config/experiment_config.hpp"
#include "episode/batch.hpp"
#include "evaluation/evaluation.hpp"
#include "flags.hpp"
#include "table.hpp"

namespace activesense::cli {
namespace {

constexpr const char* kHelp = R"(usage: activesense simulate [FLAGS]

Runs episodes of the goal-scoring task with one sensing policy and prints a summary.

  --policy P       random | ball | panning | pointing | greedy | always-ACTION |
                   PATH.json (a learned policy file) | ball-near:POLICY (a diagnostic:
                   POLICY, but looking at the ball within 30 cm of it)
                   | opponent-near:POLICY (a diagnostic: POLICY, but looking at the ball
                   while o_d, the opponent seen near the ball, is under 30 cm; --opponent)
                   (default: ball)
  --episodes N     number of episodes (default 100)
  --seed S         experiment seed; episode i is seeded from (S, i) (default: the config's, 1)
  --first I        index of the first episode (default 0)
  --opponent       add the opponent robot
  --threshold H    H_θg threshold in nats for panning or pointing (default: the config's, 1.0)
  --config FILE    experiment configuration (JSON); flags override it
  --threads T      worker threads (default: all cores); results do not depend on T
  --json           print the summary as JSON instead of a table
  --trace FILE     also write the first episode frame by frame as JSON lines to FILE
  --trace-episodes N
                   trace the first N episodes instead of one (each line has its "episode")
  --help           this text
)";

}  // namespace

void print_summary_header(std::ostream& out) {
  out << std::left << std::setw(22) << "policy" << std::right << std::setw(9) << "episodes"
      << std::setw(7) << "goals" << std::setw(8) << "misses" << std::setw(16) << "miss dist cm"
      << std::setw(7) << "kickF" << std::setw(7) << "lost" << std::setw(7) << "limit"
      << std::setw(18) << "mean return" << '\n';
}

void print_summary_row(std::ostream& out, const std::string& name, const Summary& s) {
  std::ostringstream miss, ret;
  miss << std::fixed << std::setprecision(1) << s.miss_distance_mean_cm << " ± "
       << s.miss_distance_sd_cm;
  ret << std::fixed << std::setprecision(2) << s.return_mean << " ± " << s.return_ci95();
  out << std::left << std::setw(22) << name << std::right << std::setw(9) << s.episodes
      << std::setw(7) << s.goals << std::setw(8) << s.misses << std::setw(18) << miss.str()
      << std::setw(7) << s.kick_failures << std::setw(7) << s.lost_balls << std::setw(7)
      << s.time_limits << std::setw(18) << ret.str() << '\n';
}

int simulate_command(const std::vector<std::string>& args) {
  auto flags = parse_flags(args,
                           {"policy", "episodes", "seed", "first", "threshold", "config", "threads",
                            "trace", "trace-episodes"},
                           {"opponent", "json", "help"});
  if (!flags) {
    std::cerr << "simulate: " << flags.error() << '\n';
    return 2;
  }
  if (flags->has("help")) {
    std::cout << kHelp;
    return 0;
  }
  ExperimentConfig config;
  if (auto path = flags->get("config")) {
    auto c = read_config_file(*path);
    if (!c) {
      std::cerr << "simulate: " << c.error() << '\n';
      return 2;
    }
    config = c.value();
  }
  int episodes = 100, threads = default_threads();
  std::uint64_t first = 0;
  const auto fail = [](const std::string& m, int code = 2) {
    std::cerr << "simulate: " << m << '\n';
    return code;
  };
  if (Status s = read_number<int>(flags.value(), "episodes", episodes, 1, 10'000'000); !s)
    return fail(s.error());
  if (Status s = read_number<int>(flags.value(), "threads", threads, 1, 1024); !s)
    return fail(s.error());
  if (Status s = read_number<std::uint64_t>(flags.value(), "seed", config.seed, 0, UINT64_MAX); !s)
    return fail(s.error());
  if (Status s = read_number<std::uint64_t>(flags.value(), "first", first, 0, UINT64_MAX / 2); !s)
    return fail(s.error());
  if (auto v = flags->get("threshold")) {
    auto n = parse_number<double>("threshold", *v, 0.0, 100.0);
    if (!n) return fail(n.error());
    config.panning.goal_bearing_entropy_threshold = config.pointing.goal_bearing_entropy_threshold =
        n.value();
  }
  if (flags->has("opponent")) config.episode.opponent = true;
  if (Status s = validate_config(config); !s) return fail(s.error());
  if (Status s = check_episode_memory(config, episodes, "--episodes"); !s) return fail(s.error());
  const std::string spec = flags->get("policy").value_or("ball");
  auto policy = make_policy_from_spec(spec, config);
  if (!policy) return fail(policy.error());

  int traced = 1;
  if (Status s = read_number<int>(flags.value(), "trace-episodes", traced, 1, 100000); !s)
    return fail(s.error());
  if (auto path = flags->get("trace")) {
    if (Status s = check_output_file("trace", *path); !s) return fail(s.error());
    std::ofstream trace(*path);
    if (!trace) return fail("--trace: cannot write " + *path);
    auto own = policy.value()->clone();
    for (int i = 0; i < traced; ++i) {
      std::ostringstream lines;
      auto traced_episode = run_episode(config.episode, *own, episode_seed(config.seed, first + i),
                                        TraceOptions{&lines});
      if (!traced_episode) return fail(traced_episode.error(), exit_code(traced_episode.kind()));
      const EpisodeResult& r = traced_episode.value();
      std::istringstream in(lines.str());
      for (std::string line; std::getline(in, line);)
        trace << R"({"episode":)" << first + i << ',' << line.substr(1) << '\n';
      trace << nlohmann::json{{"episode", first + i},
                              {"outcome", outcome_name(r.outcome)},
                              {"return", r.total_return},
                              {"duration_s", r.duration_s}}
                   .dump()
            << '\n';
    }
    if (!trace.flush()) return fail("--trace: error writing " + *path, 1);
  }
  const auto results = run_episodes(config.episode, *policy.value(), config.seed, first, episodes,
                                    threads, [](int done, int total) {
                                      if (done % 50 == 0 || done == total)
                                        std::cerr << "\rsimulate: " << done << "/" << total
                                                  << " episodes" << (done == total ? "\n" : "")
                                                  << std::flush;
                                    });
  if (!results) return fail(results.error(), exit_code(results.kind()));
  const Summary s = summarise(results.value());
  if (flags->has("json")) {
    nlohmann::json j = summary_to_json(s);
    j["policy"] = spec;
    j["seed"] = config.seed;
    j["opponent"] = config.episode.opponent;
    std::cout << j.dump(2) << '\n';
  } else {
    print_summary_header(std::cout);
    print_summary_row(std::cout, spec, s);
  }
  return 0;
}

}  // namespace activesense::cli
