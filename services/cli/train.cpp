// `activesense train`: the paper's learning protocol in one process. Runs batches of episodes on
// all cores, LSPI after each, and writes a results folder: the configuration, the learning curve
// (CSV and JSON lines), the policy after every batch, the final policy and the A/b warm-start
// state.
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <thread>

#include "commands.hpp"
#include "config/experiment_config.hpp"
#include "flags.hpp"
#include "progress.hpp"
#include "training/trainer.hpp"

namespace activesense::cli {
namespace {

constexpr const char* kHelp = R"(usage: activesense train --out DIR [FLAGS]

Learns a sensing policy with the paper's protocol: batches of episodes (the first with a random
policy, later ones epsilon-greedy), LSPI to a fixed point on all samples after every batch.

  --out DIR          results folder (created; refuses one that holds results unless --overwrite)
  --config FILE      experiment configuration (JSON; defaults are the paper's)
  --seed S           experiment seed (overrides the config's)
  --batches N        number of batches (overrides training.max_batches)
  --opponent         train with the opponent robot (486-feature basis)
  --warm-start FILE  start from the A, b and weights of an earlier run (its warm_start.json); a
                     run without the opponent can seed one with it
  --threads T        episode threads (default: all cores); results do not depend on T
  --save-samples     also write every transition to DIR/samples.jsonl (the `lspi` input format)
  --overwrite        replace the results in DIR
  --help             this text

Writes DIR/config.json, learning_curve.csv, learning_curve.jsonl, policy.json (final),
policies/policy-vN.json (after every batch) and warm_start.json.
)";

Status write_json(const std::filesystem::path& path, const nlohmann::json& j, int indent = 2) {
  std::ofstream out(path);
  if (!out) return error_status("cannot write " + path.string());
  out << j.dump(indent) << '\n';
  return out ? ok_status() : error_status("error writing " + path.string());
}

void write_curve_row(std::ostream& out, const BatchReport& r) {
  const Summary& s = r.summary;
  out << r.batch << ',' << r.first_episode << ',' << r.behaviour_policy_version << ',' << s.episodes
      << ',' << std::setprecision(10) << s.return_mean << ',' << s.return_ci95() << ','
      << s.success_ratio() << ',' << (s.episodes ? double(s.lost_balls) / s.episodes : 0.0) << ','
      << s.goals << ',' << s.misses << ',' << s.kick_failures << ',' << s.lost_balls << ','
      << s.time_limits << ',' << r.lspi_iterations << ','
      << (r.weight_change.empty() ? 0.0 : r.weight_change.back()) << ',' << r.converged << ','
      << r.samples << ',' << r.episodes_wall_s << ',' << r.lspi_wall_s << '\n';
}

constexpr const char* kCurveHeader =
    "batch,first_episode,behaviour_policy_version,episodes,return_mean,return_ci95,success_ratio,"
    "lost_ball_fraction,goals,misses,kick_failures,lost_balls,time_limits,lspi_iterations,"
    "last_weight_change,converged,samples,episodes_wall_s,lspi_wall_s\n";

}  // namespace

int train_command(const std::vector<std::string>& args) {
  auto flags = parse_flags(args, {"out", "config", "seed", "batches", "warm-start", "threads"},
                           {"opponent", "save-samples", "overwrite", "help"});
  const auto fail = [](const std::string& m, int code = 2) {
    std::cerr << "train: " << m << '\n';
    return code;
  };
  if (!flags) return fail(flags.error());
  if (flags->has("help")) {
    std::cout << kHelp;
    return 0;
  }
  ExperimentConfig config;
  if (auto path = flags->get("config")) {
    auto c = read_config_file(*path);
    if (!c) return fail(c.error());
    config = c.value();
  }
  if (Status s = read_number<std::uint64_t>(flags.value(), "seed", config.seed, 0, UINT64_MAX); !s)
    return fail(s.error());
  if (Status s = read_number<int>(flags.value(), "batches", config.training.max_batches, 1, 100000);
      !s)
    return fail(s.error());
  if (flags->has("opponent")) config.episode.opponent = true;
  int threads = default_threads();
  if (Status s = read_number<int>(flags.value(), "threads", threads, 1, 1024); !s)
    return fail(s.error());
  if (Status s = validate_config(config); !s) return fail(s.error());
  const auto out_flag = flags->get("out");
  if (!out_flag) return fail("--out DIR is required (see --help)");
  if (out_flag->empty()) return fail("--out must name a directory");
  const std::filesystem::path out(*out_flag);

  Trainer trainer(config, threads);
  if (auto path = flags->get("warm-start")) {
    auto j = read_json_file(*path, "warm-start");
    if (!j) return fail("--warm-start: " + j.error());
    auto w = warm_start_from_json(j.value());
    if (!w) return fail(*path + ": " + w.error());
    auto embedded = embed_warm_start(w.value(), trainer.basis());
    if (!embedded) return fail(*path + ": " + embedded.error());
    if (Status s = trainer.set_warm_start(embedded.value()); !s) return fail(s.error());
  }

  std::error_code ec;
  if (std::filesystem::exists(out, ec) && !std::filesystem::is_directory(out, ec))
    return fail("--out " + out.string() + " is a file, not a directory");
  if (std::filesystem::exists(out / "learning_curve.csv", ec) && !flags->has("overwrite"))
    return fail(out.string() + " already holds results (use --overwrite or another --out)");
  std::filesystem::create_directories(out / "policies", ec);
  if (ec) return fail("--out: cannot create " + out.string() + ": " + ec.message());
  nlohmann::json config_json = config_to_json(config);
  // The evaluation section does not change training; left out, config.json stays as it was.
  config_json.erase("evaluation");
  if (Status s = write_json(out / "config.json", config_json); !s) return fail(s.error(), 1);
  std::ofstream curve_csv(out / "learning_curve.csv"), curve_jsonl(out / "learning_curve.jsonl");
  if (!curve_csv || !curve_jsonl) return fail("cannot write the learning curve in " + out.string());
  curve_csv << kCurveHeader;
  std::ofstream samples_out;
  if (flags->has("save-samples")) {
    samples_out.open(out / "samples.jsonl");
    if (!samples_out) return fail("cannot write " + (out / "samples.jsonl").string(), 1);
  }

  std::cerr << "train: experiment '" << config.name << "', seed " << config.seed << ", "
            << config.training.max_batches << " batches of " << trainer.episodes_per_batch()
            << " episodes, basis " << trainer.basis().id() << " (" << trainer.basis().size()
            << " features), " << threads << " threads -> " << out.string() << '\n';
  const auto start = std::chrono::steady_clock::now();
  ProgressBar bar("train", config.training.max_batches * trainer.episodes_per_batch());
  while (!trainer.finished()) {
    const int batch = trainer.next_batch();
    const auto policy = trainer.behaviour_policy();
    const auto t0 = std::chrono::steady_clock::now();
    auto run = run_episodes(config.episode, *policy, config.seed, trainer.first_episode_of(batch),
                            trainer.episodes_per_batch(), threads, [&](int done, int) {
                              bar.update(batch * trainer.episodes_per_batch() + done);
                            });
    if (!run) {
      bar.finish();
      return fail(run.error(), exit_code(run.kind()));
    }
    const std::vector<EpisodeResult>& episodes = run.value();
    const double episodes_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (samples_out)
      for (const auto& e : episodes) write_sample_lines(samples_out, e);
    auto report = trainer.complete_batch(episodes, episodes_s);
    if (!report) {
      bar.finish();
      return fail(report.error() + " (results so far are in " + out.string() + ")", 1);
    }
    write_curve_row(curve_csv, report.value());
    curve_jsonl << batch_report_to_json(report.value()).dump() << '\n';
    curve_csv.flush();
    curve_jsonl.flush();
    const PolicyFile policy_file = trainer.policy_file();
    if (Status s = write_json(
            out / "policies" / ("policy-v" + std::to_string(policy_file.policy_version) + ".json"),
            policy_to_json(policy_file));
        !s)
      return fail(s.error(), 1);
    std::ostringstream note;
    note << "batch " << batch + 1 << "/" << config.training.max_batches << ": return " << std::fixed
         << std::setprecision(2) << report->summary.return_mean << ", goals "
         << std::setprecision(0) << 100.0 * report->summary.success_ratio() << " %, LSPI "
         << report->lspi_iterations << " it";
    bar.set_note(note.str());
  }
  bar.finish();
  if (Status s = write_json(out / "policy.json", policy_to_json(trainer.policy_file())); !s)
    return fail(s.error(), 1);
  if (Status s = write_json(out / "warm_start.json", warm_start_to_json(trainer.warm_start()), -1);
      !s)
    return fail(s.error(), 1);
  const double total_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::cerr << "train: done in " << std::fixed << std::setprecision(1) << total_s << " s, "
            << trainer.samples().size() << " samples; policy " << (out / "policy.json").string()
            << '\n';
  std::cout << (out / "policy.json").string() << '\n';
  return 0;
}

}  // namespace activesense::cli
