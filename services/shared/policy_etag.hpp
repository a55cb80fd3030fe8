// The ETag of a policy file: "sha256-<hex>" of its bytes, quoted. The API sends it and `policy
// pull` offers it back from the file it holds, so both sides take it from here and cannot drift.
#pragma once

#include <openssl/evp.h>

#include <string>
#include <string_view>

namespace activesense::service {

// Lower-case hex of the SHA-256 of the bytes; "" only if libcrypto fails (it does not for SHA-256).
inline std::string sha256_hex(std::string_view bytes) {
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int n = 0;
  if (EVP_Digest(bytes.data(), bytes.size(), md, &n, EVP_sha256(), nullptr) != 1) return "";
  static constexpr char kDigits[] = "0123456789abcdef";
  std::string hex;
  hex.reserve(2 * n);
  for (unsigned int i = 0; i < n; ++i) {
    hex.push_back(kDigits[md[i] >> 4]);
    hex.push_back(kDigits[md[i] & 15]);
  }
  return hex;
}

inline std::string etag_of_sha256_hex(std::string_view hex) {
  return "\"sha256-" + std::string(hex) + "\"";
}

inline std::string policy_etag(std::string_view bytes) {
  const std::string hex = sha256_hex(bytes);
  return hex.empty() ? "" : etag_of_sha256_hex(hex);
}

}  // namespace activesense::service
