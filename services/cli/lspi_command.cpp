// `activesense lspi`: LSPI offline on logged samples. Two input formats: this project's augmented
// states (JSON lines, see common/training/samples.hpp; real-robot logs can be mixed in) or generic,
// already featurized samples, so the solver can be checked against other LSPI implementations.
#include <filesystem>
#include <fstream>
#include <iostream>
#include <thread>

#include "commands.hpp"
#include "config/experiment_config.hpp"
#include "flags.hpp"
#include "lspi/lspi.hpp"
#include "policy/policy_file.hpp"
#include "training/feature_samples.hpp"
#include "training/samples.hpp"

namespace activesense::cli {
namespace {

constexpr const char* kHelp = R"(usage: activesense lspi --samples FILE --out POLICY.json [FLAGS]

Runs LSPI offline on logged samples, from zero weights.

  --samples FILE      the samples (JSON lines; '-' reads standard input)
  --out FILE          where to write the result
  --format F          states (default) | features
    states:   one transition per line,
              {"s": STATE, "a": "ball", "r": -0.05, "absorbing": false, "s_next": STATE}
              STATE = {"ball_distance_cm", "ball_bearing_rad", "goal_bearing_rad",
                       "robot_entropy", "ball_entropy", "goal_bearing_entropy", "pan_rad",
                       "target_pan_rad": [9 numbers], and with the opponent "ball_speed_cm_s",
                       "opponent_distance_cm", "opponent_free_distance_cm"}
              (what `activesense train --save-samples` writes); the output is a policy file
              with the paper's basis plus an "lspi" object with the iteration trace.
    features: one sample per line, {"phi": [[index, value], ...], "r": R, "absorbing": false,
              "next": [[[index, value], ...], ...]} with one sparse list per action in "next"
              (ignored when absorbing); needs --features K and --actions M. The output is
              {"weights": [...], "iterations", "weight_change": [...], "converged", "samples"}.
  --features K        feature count (features format)
  --actions M         action count (features format)
  --opponent          states format: use the 486-feature opponent basis
  --held-block        states format: the basis beyond the paper with a block for the held ball
  --entropy-squares   states format: the basis beyond the paper with the entropies' squares
  --gamma G           discount (default 0.9)
  --tolerance E       stop when the weight change falls below E (default 0.01)
  --max-iterations N  iteration cap (default 30)
  --ridge C           ridge term added to A's diagonal (default 0)
  --threads T         solver threads (default: all cores); results do not depend on T
  --help              this text
)";

nlohmann::json trace_json(const lspi::Solution& s, std::size_t samples) {
  return {{"iterations", s.iterations},
          {"weight_change", s.weight_change},
          {"converged", s.converged},
          {"samples", samples}};
}

}  // namespace

int lspi_command(const std::vector<std::string>& args) {
  auto flags = parse_flags(args,
                           {"samples", "out", "format", "features", "actions", "gamma", "tolerance",
                            "max-iterations", "ridge", "threads"},
                           {"opponent", "held-block", "entropy-squares", "help"});
  const auto fail = [](const std::string& m, int code = 2) {
    std::cerr << "lspi: " << m << '\n';
    return code;
  };
  if (!flags) return fail(flags.error());
  if (flags->has("help")) {
    std::cout << kHelp;
    return 0;
  }
  const auto samples_path = flags->get("samples");
  const auto out_path = flags->get("out");
  if (!samples_path || !out_path) return fail("--samples FILE and --out FILE are required");
  const std::string format = flags->get("format").value_or("states");
  if (format != "states" && format != "features")
    return fail("--format must be states or features, got '" + format + "'");

  lspi::Options options;
  options.max_iterations = 30;
  options.threads = default_threads();
  struct DoubleFlag {
    const char* name;
    double* field;
    double lo, hi;
  };
  for (const DoubleFlag& d : {DoubleFlag{"gamma", &options.gamma, 0.0, 0.999999},
                              DoubleFlag{"tolerance", &options.tolerance, 0.0, 1e12},
                              DoubleFlag{"ridge", &options.ridge, 0.0, 1e12}})
    if (auto v = flags->get(d.name)) {
      auto n = parse_number<double>(d.name, *v, d.lo, d.hi);
      if (!n) return fail(n.error());
      *d.field = n.value();
    }
  if (Status s =
          read_number<int>(flags.value(), "max-iterations", options.max_iterations, 1, 100000);
      !s)
    return fail(s.error());
  if (Status s = read_number<int>(flags.value(), "threads", options.threads, 1, 1024); !s)
    return fail(s.error());

  if (Status s = check_output_file("out", *out_path); !s) return fail(s.error());
  std::ifstream file;
  if (*samples_path != "-") {
    std::error_code ec;
    if (!std::filesystem::exists(*samples_path, ec))
      return fail("--samples " + *samples_path + " does not exist");
    if (std::filesystem::is_directory(*samples_path, ec))
      return fail("--samples " + *samples_path + " is a directory, not a file");
    file.open(*samples_path);
    if (!file) return fail("--samples: cannot open " + *samples_path);
  }
  std::istream& in = *samples_path == "-" ? std::cin : file;

  nlohmann::json result;
  if (format == "features") {
    if (!flags->get("features") || !flags->get("actions"))
      return fail("--format features needs --features K and --actions M");
    auto k = parse_number<int>("features", *flags->get("features"), 1, 1'000'000);
    if (!k) return fail(k.error());
    auto m = parse_number<int>("actions", *flags->get("actions"), 1, 256);
    if (!m) return fail(m.error());
    if (Status s = check_feature_shape(k.value(), m.value()); !s) return fail(s.error());
    FeatureSamples samples(k.value(), m.value());
    if (Status s = read_feature_samples(in, samples); !s)
      return fail(*samples_path + ": " + s.error());
    std::cerr << "lspi: " << samples.size() << " samples, " << k.value() << " features, "
              << m.value() << " actions\n";
    auto solution =
        lspi::lspi(samples.problem(), Eigen::VectorXd::Zero(k.value()), options, nullptr);
    if (!solution) return fail(solution.error(), 1);
    result = trace_json(solution.value(), samples.size());
    result["weights"] = std::vector<double>(solution->weights.data(),
                                            solution->weights.data() + solution->weights.size());
  } else {
    Basis basis;
    basis.opponent = flags->has("opponent");
    basis.held_block = flags->has("held-block");
    basis.entropy_squares = flags->has("entropy-squares");
    SampleSet samples(basis);
    if (Status s = read_sample_lines(in, samples); !s)
      return fail(*samples_path + ": " + s.error());
    if (samples.size() == 0) return fail(*samples_path + ": no samples");
    std::cerr << "lspi: " << samples.size() << " samples, basis " << basis.id() << '\n';
    auto solution = lspi::lspi(samples.problem(), Eigen::VectorXd::Zero(basis.size()), options);
    if (!solution) return fail(solution.error(), 1);
    PolicyFile policy;
    policy.experiment = "offline:" + *samples_path;
    policy.policy.basis = basis;
    policy.policy.weights.assign(solution->weights.data(),
                                 solution->weights.data() + solution->weights.size());
    result = policy_to_json(policy);
    result["lspi"] = trace_json(solution.value(), samples.size());
  }
  std::ofstream out(*out_path);
  if (!out) return fail("--out: cannot write " + *out_path, 1);
  out << result.dump(2) << '\n';
  if (!out) return fail("error writing " + *out_path, 1);
  const nlohmann::json& trace = result.contains("lspi") ? result["lspi"] : result;
  std::cerr << "lspi: " << trace["iterations"].get<int>() << " iterations"
            << (trace["converged"].get<bool>() ? "" : " (not converged)") << " -> " << *out_path
            << '\n';
  return 0;
}

}  // namespace activesense::cli
