// See page_token.hpp.
#include "page_token.hpp"

#include <charconv>

#include "crypto.hpp"

namespace activesense::api {
namespace {
constexpr std::string_view kVersion = "1";
std::string payload(std::string_view scope, std::int64_t last) {
  return std::string(kVersion) + "\n" + std::string(scope) + "\n" + std::to_string(last);
}
}  // namespace

std::string make_page_token(std::string_view secret, std::string_view scope, std::int64_t last) {
  const std::string p = payload(scope, last);
  return base64url_encode(std::to_string(last)) + "." + base64url_encode(hmac_sha256(secret, p));
}

Result<std::int64_t> read_page_token(std::string_view secret, std::string_view scope,
                                     std::string_view token) {
  using R = Result<std::int64_t>;
  const auto bad = [] {
    return R::failure(
        "page_token is not a token this listing issued (tampered, truncated or "
        "from another listing); start again without page_token");
  };
  if (token.empty() || token.size() > 200) return bad();
  const auto dot = token.find('.');
  if (dot == std::string_view::npos) return bad();
  const auto key = base64url_decode(token.substr(0, dot));
  const auto mac = base64url_decode(token.substr(dot + 1));
  if (!key || !mac || key->empty() || key->size() > 20) return bad();
  std::int64_t last = 0;
  const char* end = key->data() + key->size();
  auto [ptr, ec] = std::from_chars(key->data(), end, last);
  if (ec != std::errc() || ptr != end || last < 0 || std::to_string(last) != *key) return bad();
  if (!same_mac(*mac, hmac_sha256(secret, payload(scope, last)))) return bad();
  return last;
}

}  // namespace activesense::api
