// libFuzzer target: an experiment configuration file (read_config_file: reading, JSON, every field's
// validation). A configuration that is accepted must survive its own round trip through JSON.
#include <cstdlib>
#include <iostream>

#include "config/experiment_config.hpp"
#include "fuzz_input_file.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static activesense::fuzz::InputFile file("config");
  auto c = activesense::read_config_file(file.write(data, size));
  if (!c) return 0;
  auto again = activesense::config_from_json(activesense::config_to_json(c.value()));
  if (!again) {
    std::cerr << "an accepted configuration is refused after its round trip: " << again.error()
              << '\n';
    std::abort();
  }
  return 0;
}
