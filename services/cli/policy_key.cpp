// See policy_key.hpp.
#include "policy_key.hpp"

#include <cstdlib>
#include <filesystem>

#include "atomic_file.hpp"

namespace activesense::cli {

Result<PolicyPublicKey> resolve_public_key(const std::string* flag_value) {
  if (flag_value) return PolicyPublicKey::read_pem_file(*flag_value);
  if (const char* env = std::getenv("ACTIVESENSE_PUBLIC_KEY"); env && *env)
    return PolicyPublicKey::read_pem_file(env);
  std::error_code ec;
  if (std::filesystem::is_regular_file(kDefaultPublicKeyFile, ec))
    return PolicyPublicKey::read_pem_file(kDefaultPublicKeyFile);
  return Result<PolicyPublicKey>::failure(
      "no public key to verify policies with: --public-key FILE or $ACTIVESENSE_PUBLIC_KEY (the "
      "operator makes it with `activesense-api signing-key show-public`)");
}

Status write_signed_pair(const std::string& path, const std::string& policy_bytes,
                         const std::string& signature_line) {
  if (Status s = write_atomically(path, policy_bytes); !s) return s;
  return write_atomically(signature_path(path), signature_line + "\n");
}

}  // namespace activesense::cli
