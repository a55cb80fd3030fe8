// MACs, random bytes and base64url for the API (OpenSSL's libcrypto): page tokens (HMAC-SHA256
// under the database's secret), minted experiment ids; sha256 (fingerprints, ETags) is shared.
#pragma once

#include <optional>
#include <string>
#include <string_view>

#include "policy_etag.hpp"

namespace activesense::api {

// sha256_hex is services/shared/policy_etag.hpp's (one definition with the CLI's ETags).
using service::sha256_hex;
// The raw 32-byte MAC.
std::string hmac_sha256(std::string_view key, std::string_view data);
// Bytes from the operating system's generator (getrandom / /dev/urandom).
std::string random_bytes(std::size_t n);
std::string to_hex(std::string_view bytes);
std::string base64url_encode(std::string_view bytes);
// Nothing for text that is not unpadded base64url.
std::optional<std::string> base64url_decode(std::string_view text);
// Constant-time comparison of two MACs.
bool same_mac(std::string_view a, std::string_view b);
// gzip (RFC 1952) of the bytes, for a warm start asked for with Accept-Encoding: gzip.
std::string gzip(std::string_view bytes);

}  // namespace activesense::api
