// See access_tokens.hpp.
#include "access_tokens.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cstring>

#include "crypto.hpp"

namespace activesense::api {
namespace {

constexpr std::size_t kIdHex = 12, kSecretHex = 64, kKeyBytes = 32;

bool lower_hex(std::string_view s) {
  for (char c : s)
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return false;
  return true;
}

}  // namespace

std::string_view scope_name(Scope s) { return s == Scope::kWrite ? "write" : "read"; }

std::optional<Scope> parse_scope(std::string_view text) {
  if (text == "read") return Scope::kRead;
  if (text == "write") return Scope::kWrite;
  return std::nullopt;
}

std::optional<TokenParts> parse_token(std::string_view text) {
  if (text.size() != 3 + kIdHex + 1 + kSecretHex || text.substr(0, 3) != "as_" ||
      text[3 + kIdHex] != '_')
    return std::nullopt;
  TokenParts t{std::string(text.substr(3, kIdHex)), std::string(text.substr(4 + kIdHex))};
  if (!lower_hex(t.id) || !lower_hex(t.secret)) return std::nullopt;
  return t;
}

std::string token_text(const TokenParts& t) { return "as_" + t.id + "_" + t.secret; }

TokenParts new_token() {
  return {to_hex(random_bytes(kIdHex / 2)), to_hex(random_bytes(kSecretHex / 2))};
}

std::string token_hash(std::string_view key, std::string_view secret) {
  return hmac_sha256(key, secret);
}

Result<std::string> load_or_make_token_key(const std::string& path, std::size_t tokens_stored) {
  using R = Result<std::string>;
  for (int attempt = 0; attempt < 2; ++attempt) {
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NOFOLLOW);
    if (fd >= 0) {
      std::string key(kKeyBytes + 1, '\0');
      std::size_t got = 0;
      for (;;) {
        const ssize_t n = ::read(fd, key.data() + got, key.size() - got);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) break;
        got += static_cast<std::size_t>(n);
        if (got == key.size()) break;
      }
      ::close(fd);
      // A short file may be another process's key half-written: read again once.
      if (got == kKeyBytes) return R(key.substr(0, kKeyBytes));
      if (attempt == 0 && got < kKeyBytes) {
        ::usleep(100000);
        continue;
      }
      return R::failure("the token key " + path + " is not a key of " + std::to_string(kKeyBytes) +
                        " bytes (it has " + (got > kKeyBytes ? "more" : std::to_string(got)) + ")");
    }
    if (errno != ENOENT)
      return R::failure("cannot read the token key " + path + ": " + std::strerror(errno));
    if (tokens_stored > 0)
      return R::failure("the token key " + path + " is missing, but the database holds " +
                        std::to_string(tokens_stored) +
                        " token(s) stored under it: restore the file (a new key would void them "
                        "all), or name it with --token-key");
    const int out = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
    if (out < 0) {
      if (errno == EEXIST) continue;  // made by another process meanwhile
      return R::failure("cannot create the token key " + path + ": " + std::strerror(errno));
    }
    const std::string key = random_bytes(kKeyBytes);
    const bool ok = ::write(out, key.data(), key.size()) == static_cast<ssize_t>(key.size()) &&
                    ::fsync(out) == 0;
    ::close(out);
    if (!ok) {
      ::unlink(path.c_str());
      return R::failure("cannot write the token key " + path + ": " + std::strerror(errno));
    }
    return R(key);
  }
  return R::failure("the token key " + path + " is being written by another process; retry");
}

Result<std::int64_t> parse_duration_s(std::string_view text) {
  using R = Result<std::int64_t>;
  const auto bad = [&] {
    return R::failure(
        "a duration is a whole number and a unit s, m, h or d (e.g. 90d, 12h), "
        "from 1 s to 3650 d; got '" +
        std::string(text.substr(0, 64)) + "'");
  };
  if (text.size() < 2 || text.size() > 12) return bad();
  const char unit = text.back();
  const std::string_view digits = text.substr(0, text.size() - 1);
  if (digits.find_first_not_of("0123456789") != std::string_view::npos) return bad();
  std::int64_t n = 0;
  auto [p, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), n);
  if (ec != std::errc() || p != digits.data() + digits.size()) return bad();
  const std::int64_t per = unit == 's'   ? 1
                           : unit == 'm' ? 60
                           : unit == 'h' ? 3600
                           : unit == 'd' ? 86400
                                         : 0;
  constexpr std::int64_t kMax = std::int64_t{3650} * 86400;
  if (per == 0 || n < 1 || n > kMax / per) return bad();
  return n * per;
}

}  // namespace activesense::api
