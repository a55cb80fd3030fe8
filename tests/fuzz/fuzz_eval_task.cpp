// libFuzzer target: an evaluation order's task_json as the worker reads it (task_from_json, then
// its settings applied to a configuration with apply_tuned), the part of a WorkOrder that
// common/wire leaves to the evaluation room.
#include <string_view>

#include "config/experiment_config.hpp"
#include "evaluation/evaluation.hpp"
#include "evaluation/experiment_evaluation.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto t = activesense::task_from_json(text);
  if (!t) return 0;
  activesense::ExperimentConfig config;
  (void)activesense::apply_tuned(config, t->settings);
  return 0;
}
