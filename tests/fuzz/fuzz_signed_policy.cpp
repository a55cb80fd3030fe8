// libFuzzer target: a signed policy as a robot checks it. The input is the FILE.sig line, a
// newline, then the policy bytes; both go through verify_signed_policy (what `policy pull` checks
// before it writes) and, as FILE and FILE.sig on disk, through read_signed_policy_file (what
// `policy act` and the robot library read). The key is fixed. Accepted means the line is exactly
// the key's own signature line of the bytes (Ed25519 is deterministic and OpenSSL refuses
// non-canonical signatures: anything else accepted would be a forgery), and both readers agree.
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <string>
#include <string_view>

#include "fuzz_input_file.hpp"
#include "policy/policy_file.hpp"
#include "policy/policy_signature.hpp"

namespace {

std::string_view trimmed(std::string_view s) {
  const auto first = s.find_first_not_of(" \t\r\n");
  if (first == std::string_view::npos) return {};
  return s.substr(first, s.find_last_not_of(" \t\r\n") - first + 1);
}

[[noreturn]] void fail(const std::string& why) {
  std::cerr << why << '\n';
  std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace activesense;
  // The key the committed seeds are signed with (tests/fuzz/corpus/fuzz_signed_policy).
  static const PolicySigningKey key = PolicySigningKey::from_seed(std::string(32, 'z')).value();
  static fuzz::InputFile policy_file("signed-policy");
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  const auto newline = input.find('\n');
  const std::string_view line = input.substr(0, newline);
  const std::string_view bytes =
      newline == std::string_view::npos ? std::string_view() : input.substr(newline + 1);

  auto in_memory = verify_signed_policy(bytes, line, key.public_key(), "fuzz");
  if (in_memory && trimmed(line) != key.signature_line(bytes))
    fail("a signature line other than the key's own was accepted");
  // A line of other bytes makes the file reader wait and read again (a writer between its two
  // renames): it is the in-memory refusal already, and not worth 100 ms an input.
  if (!in_memory && in_memory.kind() == ErrorKind::kConflict) return 0;
  const std::string& path =
      policy_file.write(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size());
  std::ofstream(signature_path(path), std::ios::binary | std::ios::trunc) << line;
  auto from_file = read_signed_policy_file(path, key.public_key());
  if (from_file.ok() != in_memory.ok())
    fail("the file reader and the in-memory check disagree: " +
         (from_file ? std::string("file accepted") : from_file.error()) + " / " +
         (in_memory ? std::string("memory accepted") : in_memory.error()));
  if (from_file && policy_to_json(from_file.value()) != policy_to_json(in_memory.value()))
    fail("the two readers read different policies");
  return 0;
}
