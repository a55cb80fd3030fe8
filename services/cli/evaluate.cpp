// `activesense evaluate` and `activesense tune-baseline`: strategies compared on the same seeds
// (Table 1 columns with 95 % intervals, the first policy against each other one paired episode
// by episode, what each looks at by ball distance, per-episode outcomes in the JSON) and the
// sweeps that tune the hand-made baselines to their best mean return.
#include <fstream>
#include <iomanip>
#include <iostream>
#include <sstream>
#include <thread>

#include "commands.hpp"
#include "evaluation/evaluation.hpp"
#include "flags.hpp"
#include "policy/policy_file.hpp"
#include "results_tables.hpp"
#include "table.hpp"

namespace activesense::cli {
namespace {

constexpr const char* kEvaluateHelp = R"(usage: activesense evaluate [FLAGS]

Runs every policy on the same episode seeds and prints the paper's Table 1 columns (goals,
misses, miss distance mean ± sd, kick failures) plus lost balls, time limits and the mean return
with 95 % intervals; then the first policy against each of the others on the same episodes:
the mean return difference (paired t: 95 % interval, p-value) and exact McNemar tests on goals
and on lost balls.

  --policies LIST   comma-separated: random | ball | panning | pointing | greedy |
                    always-ACTION | PATH.json | ball-near:POLICY (a diagnostic: POLICY, but
                    looking at the ball within 30 cm of it, as the baselines do)
                    | opponent-near:POLICY (a diagnostic: POLICY, but looking at the ball
                    while o_d, the opponent seen near the ball, is under 30 cm; --opponent)
                    (default: pointing,panning,greedy)
  --tuned LIST      comma-separated tune-baseline outputs whose best settings to apply
  --protocol P      random (default): --episodes random starts; robot: the paper's real-robot
                    protocol, 3 robot starts x 5 ball positions within 2 m of the goal, 3 runs
  --episodes N      episodes per policy for the random protocol (default 1000)
  --seed S          evaluation seed (default 2001; keep it apart from training and tuning seeds)
  --config FILE     experiment configuration (JSON)
  --opponent        with the opponent robot
  --threads T       episode threads (default: all cores)
  --profile         also print how often each policy looks at what, by ball distance
  --json FILE       also write everything as JSON (one line) to FILE, with every episode's
                    index, seed, outcome, return, duration and decisions per policy, the paired
                    rows and, with --opponent, what each looks at by opponent distance o_d
  --help            this text
)";

constexpr const char* kTuneHelp = R"(usage: activesense tune-baseline --strategy S [FLAGS]

Sweeps a baseline's parameter and keeps the setting with the highest mean return, as the paper
tunes its hand-made strategies: the H_θg threshold of panning and pointing, or the entropy
weights of the greedy uncertainty-reduction rule.

  --strategy S      panning | pointing | greedy
  --values LIST     thresholds to try, comma-separated (default 0, 0.25, ..., 3; not for greedy)
  --episodes N      episodes per setting (default 500)
  --seed S          tuning seed (default 1001; keep it apart from the evaluation seed)
  --config FILE     experiment configuration (JSON)
  --opponent        with the opponent robot
  --threads T       episode threads (default: all cores)
  --out FILE        write the sweep and the best setting as JSON (what evaluate --tuned reads)
  --help            this text
)";

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  std::string item;
  while (std::getline(in, item, ','))
    if (!item.empty()) out.push_back(item);
  return out;
}

// The flags evaluate and tune-baseline share.
struct Common {
  ExperimentConfig config;
  std::uint64_t seed = 0;
  int episodes = 0;
  int threads = 1;
};

Result<Common> read_common(const Flags& flags, std::uint64_t default_seed, int default_episodes) {
  using R = Result<Common>;
  Common c;
  if (auto path = flags.get("config")) {
    auto cfg = read_config_file(*path);
    if (!cfg) return R::failure(cfg.error());
    c.config = cfg.value();
  }
  if (flags.has("opponent")) c.config.episode.opponent = true;
  c.seed = default_seed;
  if (Status s = read_number<std::uint64_t>(flags, "seed", c.seed, 0, UINT64_MAX); !s)
    return R::failure(s.error());
  c.episodes = default_episodes;
  if (Status s = read_number<int>(flags, "episodes", c.episodes, 1, 10'000'000); !s)
    return R::failure(s.error());
  c.threads = default_threads();
  if (Status s = read_number<int>(flags, "threads", c.threads, 1, 1024); !s)
    return R::failure(s.error());
  if (Status s = validate_config(c.config); !s) return s.error_value();
  if (Status s = check_episode_memory(c.config, c.episodes, "--episodes"); !s)
    return s.error_value();
  for (const char* output : {"json", "out"})
    if (auto path = flags.get(output))
      if (Status s = check_output_file(output, *path); !s) return s.error_value();
  return c;
}

Status apply_tuned_files(ExperimentConfig& config, const std::string& list) {
  for (const auto& path : split(list)) {
    auto parsed = read_json_file(path, "tuned");
    if (!parsed) return error_status("--tuned: " + parsed.error());
    const nlohmann::json& j = parsed.value();
    if (!j.is_object() || !j.contains("tuned"))
      return error_status("--tuned: " + path + " is not a tune-baseline output (no \"tuned\")");
    if (Status s = apply_tuned(config, j["tuned"]); !s)
      return error_status(path + ": " + s.error());
  }
  return ok_status();
}

void print_profile(std::ostream& out, const Evaluation& e) {
  out << "\n" << e.policy << ": share of decisions per action, by estimated ball distance\n";
  out << std::setw(12) << "distance";
  for (auto n : kSensingActionNames) out << std::setw(9) << n.substr(0, 8);
  out << std::setw(10) << "decisions\n";
  for (std::size_t bin = 0; bin < e.profile.counts.size(); ++bin) {
    std::ostringstream label;
    label << (bin == 0 ? 0 : static_cast<int>(kProfileEdgesCm[bin - 1])) << "-";
    if (bin < kProfileEdgesCm.size()) label << static_cast<int>(kProfileEdgesCm[bin]);
    label << " cm";
    long total = 0;
    for (long c : e.profile.counts[bin]) total += c;
    out << std::setw(12) << label.str();
    for (long c : e.profile.counts[bin])
      out << std::setw(8) << std::fixed << std::setprecision(1) << (total ? 100.0 * c / total : 0.0)
          << '%';
    out << std::setw(9) << total << '\n';
  }
}

}  // namespace

int evaluate_command(const std::vector<std::string>& args) {
  auto flags = parse_flags(
      args, {"policies", "tuned", "protocol", "episodes", "seed", "config", "threads", "json"},
      {"opponent", "profile", "help"});
  const auto fail = [](const std::string& m, int code = 2) {
    std::cerr << "evaluate: " << m << '\n';
    return code;
  };
  if (!flags) return fail(flags.error());
  if (flags->has("help")) {
    std::cout << kEvaluateHelp;
    return 0;
  }
  auto common = read_common(flags.value(), 2001, 1000);
  if (!common) return fail(common.error());
  ExperimentConfig& config = common->config;
  if (auto list = flags->get("tuned"))
    if (Status s = apply_tuned_files(config, *list); !s) return fail(s.error());
  auto protocol = protocol_named(flags->get("protocol").value_or("random"));
  if (!protocol) return fail(protocol.error());
  const auto specs = split(flags->get("policies").value_or("pointing,panning,greedy"));
  if (specs.empty()) return fail("--policies is empty");
  std::vector<std::unique_ptr<SensingPolicy>> policies;
  for (const auto& spec : specs) {
    auto p = make_policy_from_spec(spec, config);
    if (!p) return fail(p.error());
    policies.push_back(std::move(p.value()));
  }
  std::vector<Evaluation> results;
  for (std::size_t i = 0; i < specs.size(); ++i) {
    auto e = evaluate(config.episode, *policies[i], specs[i], protocol.value(), common->seed,
                      common->episodes, common->threads, [&](int done, int total) {
                        if (done % 100 == 0 || done == total)
                          std::cerr << "\revaluate: " << specs[i] << " " << done << "/" << total
                                    << (done == total ? "\n" : "") << std::flush;
                      });
    if (!e) return fail(e.error(), exit_code(e.kind()));
    results.push_back(std::move(e.value()));
  }
  print_summary_header(std::cout);
  for (const auto& e : results) print_summary_row(std::cout, e.policy, e.summary);
  std::cout << "\nsuccess ratio (95 % interval):";
  for (const auto& e : results)
    std::cout << "  " << e.policy << " " << std::fixed << std::setprecision(3)
              << e.summary.success_ratio() << " ± " << e.summary.success_ci95();
  std::cout << '\n';
  auto paired = paired_against_first(results);
  if (!paired) return fail(paired.error(), 1);
  nlohmann::json paired_json = nlohmann::json::array();
  for (std::size_t i = 0; i < paired->size(); ++i)
    paired_json.push_back(
        paired_comparison_to_json((*paired)[i], results[0].episodes, results[i + 1].episodes));
  if (!paired_json.empty()) {
    std::cout << '\n';
    print_paired(std::cout, paired_json);
  }
  if (flags->has("profile"))
    for (const auto& e : results) print_profile(std::cout, e);
  if (auto path = flags->get("json")) {
    nlohmann::json j = {
        {"protocol", flags->get("protocol").value_or("random")},
        {"seed", common->seed},
        {"opponent", config.episode.opponent},
        {"panning",
         {{"goal_bearing_entropy_threshold", config.panning.goal_bearing_entropy_threshold}}},
        {"pointing",
         {{"goal_bearing_entropy_threshold", config.pointing.goal_bearing_entropy_threshold}}},
        {"greedy",
         {{"robot_weight", config.greedy.robot_weight},
          {"ball_weight", config.greedy.ball_weight},
          {"goal_bearing_weight", config.greedy.goal_bearing_weight}}},
        {"results", nlohmann::json::array()}};
    for (const auto& e : results) j["results"].push_back(evaluation_to_json(e));
    j["paired"] = paired_json;
    std::ofstream out(*path);
    if (!out) return fail("cannot write " + *path, 1);
    // On one line: indented, the per-episode columns take a line an episode (2.3 times the size).
    out << j.dump() << '\n';
  }
  return 0;
}

int tune_baseline_command(const std::vector<std::string>& args) {
  auto flags =
      parse_flags(args, {"strategy", "values", "episodes", "seed", "config", "threads", "out"},
                  {"opponent", "help"});
  const auto fail = [](const std::string& m, int code = 2) {
    std::cerr << "tune-baseline: " << m << '\n';
    return code;
  };
  if (!flags) return fail(flags.error());
  if (flags->has("help")) {
    std::cout << kTuneHelp;
    return 0;
  }
  auto common = read_common(flags.value(), 1001, 500);
  if (!common) return fail(common.error());
  const auto strategy = flags->get("strategy");
  if (!strategy) return fail("--strategy is required (panning, pointing or greedy)");
  std::vector<double> values;
  if (auto list = flags->get("values")) {
    if (*strategy == "greedy") return fail("--values is for panning and pointing thresholds");
    for (const auto& v : split(*list)) {
      auto n = parse_number<double>("values", v, 0.0, 100.0);
      if (!n) return fail(n.error());
      values.push_back(n.value());
    }
  }
  auto candidates = tune_candidates(*strategy, values);
  if (!candidates) return fail(candidates.error());

  TuneResult sweep;
  sweep.strategy = *strategy;
  print_summary_header(std::cout);
  for (std::size_t i = 0; i < candidates->size(); ++i) {
    ExperimentConfig config = common->config;
    const nlohmann::json& params = candidates.value()[i];
    if (Status s = apply_tuned(config, params); !s) return fail(s.error());
    auto policy = make_policy_from_spec(*strategy, config);
    if (!policy) return fail(policy.error());
    auto evaluated = evaluate(config.episode, *policy.value(), *strategy, Protocol::kRandomStarts,
                              common->seed, common->episodes, common->threads);
    if (!evaluated) return fail(evaluated.error(), exit_code(evaluated.kind()));
    const Evaluation& e = evaluated.value();
    sweep.add({params, e.summary});
    print_summary_row(std::cout, params[*strategy].dump(), e.summary);
    std::cerr << "tune-baseline: " << i + 1 << "/" << candidates->size() << " settings\n";
  }
  const TunePoint& best = sweep.points[sweep.best];
  std::cout << "best: " << best.params.dump() << " (mean return " << std::fixed
            << std::setprecision(3) << best.summary.return_mean << " ± "
            << best.summary.return_ci95() << ")\n";
  if (auto path = flags->get("out")) {
    nlohmann::json j = {{"strategy", *strategy},
                        {"seed", common->seed},
                        {"episodes", common->episodes},
                        {"opponent", common->config.episode.opponent},
                        {"points", tune_points_to_json(sweep, summary_to_json)},
                        {"tuned", best.params},
                        {"best", summary_to_json(best.summary)}};
    std::ofstream out(*path);
    if (!out) return fail("cannot write " + *path, 1);
    out << j.dump(2) << '\n';
  }
  return 0;
}

}  // namespace activesense::cli
