// libFuzzer target: the logged-sample file `activesense lspi` learns from (JSON lines of augmented
// states, read_sample_lines), under the paper's basis and the largest one.
#include <sstream>
#include <string>

#include "training/samples.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  activesense::Basis wide;
  wide.opponent = true;
  wide.held_block = true;
  wide.entropy_squares = true;
  for (const activesense::Basis& basis : {activesense::Basis{}, wide}) {
    activesense::SampleSet samples(basis);
    std::istringstream in(text);
    (void)activesense::read_sample_lines(in, samples);
  }
  return 0;
}
