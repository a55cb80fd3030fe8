// Bearer tokens of the API: `as_<id>_<secret>` (id: 12 hex digits, shown in lists and logs;
// secret: 64 hex digits, 256 random bits, shown once at creation). Only HMAC-SHA256(key, secret)
// is stored, under a key kept in a file of its own next to the database (DB.token-key, mode 0600).
// Why HMAC and not PBKDF2: the secret is 256 random bits, so a slow hash adds nothing against
// guessing and would cost every request a key derivation; the key (not in the database) means a
// copied database alone cannot even test a guess. Compared in constant time (CRYPTO_memcmp).
// Scopes: read (GET, HEAD) and write (POST, DELETE; implies read).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "status/result.hpp"

namespace activesense::api {

enum class Scope { kRead, kWrite };
std::string_view scope_name(Scope s);
std::optional<Scope> parse_scope(std::string_view text);

struct TokenParts {
  std::string id;      // 12 lowercase hex digits
  std::string secret;  // 64 lowercase hex digits
};
// Nothing for anything but exactly `as_<12 hex>_<64 hex>` (lowercase).
std::optional<TokenParts> parse_token(std::string_view text);
std::string token_text(const TokenParts& t);
// A fresh id and secret from the operating system's generator.
TokenParts new_token();
// What the database keeps of a token's secret.
std::string token_hash(std::string_view key, std::string_view secret);

// The HMAC key at `path`: read when the file is there (exactly 32 bytes), else made and written
// with mode 0600 (O_EXCL: two processes starting at once agree on one key) — unless
// `tokens_stored` > 0: a new key would silently void every stored token, so a missing key is then
// an error.
Result<std::string> load_or_make_token_key(const std::string& path, std::size_t tokens_stored);

// A duration such as 90d, 12h, 30m or 3600s: from 1 s to 10 years, whole units only.
Result<std::int64_t> parse_duration_s(std::string_view text);

}  // namespace activesense::api
