// libFuzzer target: the featurized-sample file of `activesense lspi --format features`
// (read_feature_samples), at the shape of its two seeds: the CLI test's hand case (2 features,
// 1 action) and the first lines of tests/data/lstdq-synthetic written in this format (324
// features, 9 actions). What the reader accepts must be what LSPI may rely on: every next-state
// list within max_next_nonzeros and its indices within the features; at the small shape LSTDQ
// runs on it too (an error such as a singular A is an answer, a crash is not).
#include <sstream>
#include <string>
#include <vector>

#include "training/feature_samples.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  struct Shape {
    int features, actions;
  };
  for (const Shape shape : {Shape{2, 1}, Shape{324, 9}}) {
    activesense::FeatureSamples samples(shape.features, shape.actions);
    std::istringstream in(text);
    if (!activesense::read_feature_samples(in, samples)) continue;
    const activesense::lspi::Problem& p = samples.problem();
    std::vector<int> idx(static_cast<std::size_t>(p.max_next_nonzeros));
    std::vector<double> val(idx.size());
    for (std::size_t t = 0; t < p.size(); ++t)
      for (int a = 0; a < shape.actions; ++a) {
        const int n = p.next_features(p.next_state[t], a, idx.data(), val.data());
        if (n < 0 || n > p.max_next_nonzeros) __builtin_trap();
        for (int k = 0; k < n; ++k)
          if (idx[k] < 0 || idx[k] >= shape.features) __builtin_trap();
      }
    if (shape.features == 2) {
      activesense::lspi::Options options;
      options.max_iterations = 2;
      (void)activesense::lspi::lspi(p, Eigen::VectorXd::Zero(shape.features), options);
    }
  }
  return 0;
}
