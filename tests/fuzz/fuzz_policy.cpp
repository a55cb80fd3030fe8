// libFuzzer target: a policy file as a worker reads it, or a robot with --allow-unsigned
// (read_policy_file; fuzz_signed_policy adds the signature check). An accepted policy must survive
// its round trip.
#include <cstdlib>
#include <iostream>

#include "fuzz_input_file.hpp"
#include "policy/policy_file.hpp"
#include "policy/sensing_policy.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static activesense::fuzz::InputFile file("policy");
  auto p = activesense::read_policy_file(file.write(data, size));
  if (!p) return 0;
  auto again = activesense::policy_from_json(activesense::policy_to_json(p.value()));
  if (!again) {
    std::cerr << "an accepted policy is refused after its round trip: " << again.error() << '\n';
    std::abort();
  }
  return 0;
}
