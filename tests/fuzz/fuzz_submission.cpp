// libFuzzer target: the body of POST /api/v1/experiments as the API parses it (strict JSON, then
// every field and the whole configuration). An accepted submission has a fingerprint and a
// configuration that parses again.
#include <cstdlib>
#include <iostream>
#include <string_view>

#include "config/experiment_config.hpp"
#include "submission.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto body = activesense::api::parse_json_strictly(text, "request body");
  if (!body) return 0;
  auto s = activesense::api::parse_submission(body.value());
  if (!s) return 0;
  auto config = activesense::api::parse_json_strictly(s->config_json, "stored configuration");
  if (s->fingerprint.size() != 64 || !config ||
      !activesense::config_from_json(config.value())) {
    std::cerr << "an accepted submission stores what it cannot read again\n";
    std::abort();
  }
  return 0;
}
