// The HTTP client of activesense-api; see api_client.hpp.
#include "api_client.hpp"

#include <httplib.h>
#include <pthread.h>
#include <signal.h>
#include <openssl/err.h>
#include <openssl/pem.h>
#include <openssl/x509.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>

namespace activesense::cli {
namespace {

constexpr const char* kApiPrefix = "/api/v1";

ErrorKind kind_of_status(int status) {
  switch (status) {
    case 400:
    case 405:
    case 411:
    case 413:
    case 415:
      return ErrorKind::kInvalidArgument;
    case 404:
      return ErrorKind::kNotFound;
    case 409:
      return ErrorKind::kConflict;
    case 429:
    case 502:
    case 503:
    case 504:
      return ErrorKind::kUnavailable;
    default:
      return ErrorKind::kInternal;
  }
}

bool host_char(char c) {
  return std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '.';
}

// The API's error vocabulary is upper case words joined by '_'; anything else is shown as text.
bool looks_like_error_code(const std::string& code) {
  if (code.empty() || code.size() > 64) return false;
  for (char c : code)
    if (!(std::isupper(static_cast<unsigned char>(c)) ||
          std::isdigit(static_cast<unsigned char>(c)) || c == '_'))
      return false;
  return true;
}

// SIGPIPE held off for one request in this thread. OpenSSL writes to its socket with write(), not
// send(MSG_NOSIGNAL), so an HTTPS request (or the TLS probe below) to a server that closes the
// connection raised SIGPIPE and ended the command with exit 141 and no message. Blocked, the
// write fails with EPIPE and becomes the request's error; a SIGPIPE raised meanwhile (it is the
// writing thread's) is taken before the mask is restored. The process's own handling is left as
// it is, so a closed standard output still ends the command.
class SigpipeHeld {
 public:
  SigpipeHeld() {
    sigemptyset(&pipe_);
    sigaddset(&pipe_, SIGPIPE);
    sigset_t pending;
    sigpending(&pending);
    was_pending_ = sigismember(&pending, SIGPIPE) == 1;
    pthread_sigmask(SIG_BLOCK, &pipe_, &old_);
  }
  ~SigpipeHeld() {
    if (!was_pending_) {
      const timespec now{0, 0};
      while (sigtimedwait(&pipe_, nullptr, &now) == SIGPIPE) {
      }
    }
    pthread_sigmask(SIG_SETMASK, &old_, nullptr);
  }
  SigpipeHeld(const SigpipeHeld&) = delete;
  SigpipeHeld& operator=(const SigpipeHeld&) = delete;

 private:
  sigset_t pipe_, old_;
  bool was_pending_ = false;
};

// Connect, read and write timeouts in seconds (cpp-httplib takes seconds and microseconds).
template <class Client>
void set_timeouts(Client& http, double connect_s, double read_s) {
  const auto split = [](double s) {
    const double whole = std::floor(s);
    return std::pair{static_cast<time_t>(whole), static_cast<time_t>((s - whole) * 1e6)};
  };
  const auto [cs, cus] = split(connect_s);
  const auto [rs, rus] = split(read_s);
  http.set_connection_timeout(cs, cus);
  http.set_read_timeout(rs, rus);
  http.set_write_timeout(rs, rus);
}

// Whether the server at the URL's host and port completes a TLS handshake and answers over it: a
// plain-HTTP request to an HTTPS port reads no answer, but so does one to a server that crashed,
// closed or stalled, and only the first is mended by https://. The probe trusts any certificate,
// since it only asks which protocol the port speaks, and so sends no token.
bool answers_over_tls(const ApiUrl& url, double connect_s, double read_s) {
  ApiUrl tls = url;
  tls.scheme = "https";
  httplib::Client probe(tls.text());
  probe.enable_server_certificate_verification(false);
  probe.set_follow_location(false);
  set_timeouts(probe, connect_s, std::min(read_s, 5.0));
  const SigpipeHeld held;
  return static_cast<bool>(probe.Get("/healthz"));
}

std::string shown_seconds(double s) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", s);
  return b;
}

}  // namespace

Result<ApiUrl> parse_api_url(std::string_view text, std::string_view source) {
  const auto bad = [&](const std::string& why) {
    return Result<ApiUrl>::failure(std::string(source) +
                                   " must be a URL http[s]://HOST[:PORT] (e.g. " + kDefaultApiUrl +
                                   "), got '" + printable(text, 200) + "': " + why);
  };
  if (text.size() > 2048) return bad("longer than 2048 characters");
  for (char c : text)
    if (static_cast<unsigned char>(c) <= 0x20 || static_cast<unsigned char>(c) >= 0x7f)
      return bad("spaces, control and non-ASCII characters are not allowed");
  const auto sep = text.find("://");
  if (sep == std::string_view::npos) return bad("no scheme (http://)");
  ApiUrl url;
  for (char c : text.substr(0, sep))
    url.scheme += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (url.scheme != "http" && url.scheme != "https") return bad("the scheme must be http or https");
  std::string_view rest = text.substr(sep + 3);
  if (!rest.empty() && rest.back() == '/') rest.remove_suffix(1);
  if (rest.find_first_of("/?#") != std::string_view::npos)
    return bad("a path, query or fragment is not allowed (the API is at the server's root)");
  if (rest.find('@') != std::string_view::npos) return bad("a user name is not allowed");
  std::string_view port_text;
  if (!rest.empty() && rest.front() == '[') {
    const auto close = rest.find(']');
    if (close == std::string_view::npos) return bad("an IPv6 address needs its closing ']'");
    const std::string_view inner = rest.substr(1, close - 1);
    if (inner.empty()) return bad("the IPv6 address is empty");
    for (char c : inner)
      if (!(std::isxdigit(static_cast<unsigned char>(c)) || c == ':' || c == '.'))
        return bad("'" + std::string(inner) + "' is not an IPv6 address");
    url.host = std::string(rest.substr(0, close + 1));
    rest.remove_prefix(close + 1);
    if (!rest.empty() && rest.front() != ':') return bad("unexpected text after the address");
    if (!rest.empty()) port_text = rest.substr(1);
    if (!rest.empty() && port_text.empty()) return bad("the port is empty");
  } else {
    const auto colon = rest.find(':');
    url.host = std::string(rest.substr(0, colon));
    if (colon != std::string_view::npos) {
      port_text = rest.substr(colon + 1);
      if (port_text.empty()) return bad("the port is empty");
    }
    if (url.host.empty()) return bad("the host is empty");
    if (url.host.size() > 253) return bad("the host is longer than 253 characters");
    for (char c : url.host)
      if (!host_char(c)) return bad("the host may only have letters, digits, '-' and '.'");
  }
  url.port = url.scheme == "https" ? 443 : 80;
  if (!port_text.empty()) {
    if (port_text.size() > 5) return bad("the port must be between 1 and 65535");
    int port = 0;
    for (char c : port_text) {
      if (!std::isdigit(static_cast<unsigned char>(c)))
        return bad("the port must be between 1 and 65535");
      port = port * 10 + (c - '0');
    }
    if (port < 1 || port > 65535) return bad("the port must be between 1 and 65535");
    url.port = port;
  }
  return url;
}

Result<ApiUrl> resolve_api_url(const std::string* flag_value) {
  if (flag_value) return parse_api_url(*flag_value, "--api");
  if (const char* env = std::getenv("ACTIVESENSE_API"); env && *env)
    return parse_api_url(env, "ACTIVESENSE_API");
  return parse_api_url(kDefaultApiUrl, "the default API URL");
}

namespace {

Result<std::string> checked_token(std::string text, const std::string& source) {
  const auto not_space = [](unsigned char c) { return !std::isspace(c); };
  text.erase(text.begin(), std::find_if(text.begin(), text.end(), not_space));
  text.erase(std::find_if(text.rbegin(), text.rend(), not_space).base(), text.end());
  if (text.empty() || text.size() > 1024)
    return Result<std::string>::failure(source + ": a token is 1 to 1024 characters, got " +
                                        std::to_string(text.size()));
  for (char c : text)
    if (static_cast<unsigned char>(c) <= 0x20 || static_cast<unsigned char>(c) >= 0x7f)
      return Result<std::string>::failure(
          source + ": a token has only visible ASCII characters (no space or control character)");
  return text;
}

Result<std::string> token_from_file(const std::string& path, const std::string& source) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Result<std::string>::failure(source + ": cannot read the token file " + path);
  std::string text(4097, '\0');
  in.read(text.data(), static_cast<std::streamsize>(text.size()));
  text.resize(static_cast<std::size_t>(in.gcount()));
  if (text.size() > 4096)
    return Result<std::string>::failure(source + ": the token file " + path +
                                        " is over 4 KiB (a token is one line)");
  return checked_token(std::move(text), source + " " + path);
}

}  // namespace

Result<std::string> resolve_token(const std::string* token_flag, const std::string* file_flag) {
  if (token_flag) return checked_token(*token_flag, "--token");
  if (file_flag) return token_from_file(*file_flag, "--token-file");
  if (const char* env = std::getenv("ACTIVESENSE_TOKEN"); env && *env)
    return checked_token(env, "ACTIVESENSE_TOKEN");
  if (const char* env = std::getenv("ACTIVESENSE_TOKEN_FILE"); env && *env)
    return token_from_file(env, "ACTIVESENSE_TOKEN_FILE");
  std::error_code ec;
  if (std::filesystem::is_regular_file(kDefaultTokenFile, ec))
    return token_from_file(kDefaultTokenFile, "the default token file");
  return std::string();
}

std::string url_encode(std::string_view value) {
  static constexpr char kHex[] = "0123456789ABCDEF";
  std::string out;
  for (char c : value) {
    const auto u = static_cast<unsigned char>(c);
    if (std::isalnum(u) || c == '-' || c == '_' || c == '.' || c == '~') {
      out += c;
    } else {
      out += '%';
      out += kHex[u >> 4];
      out += kHex[u & 15];
    }
  }
  return out;
}

std::string printable(std::string_view text, std::size_t max_bytes) {
  std::string out;
  const bool cut = text.size() > max_bytes;
  std::size_t n = cut ? max_bytes : text.size();
  // Never end inside a UTF-8 sequence.
  while (cut && n > 0 && (static_cast<unsigned char>(text[n]) & 0xC0) == 0x80) --n;
  out.reserve(n + 3);
  for (std::size_t i = 0; i < n; ++i) {
    const auto u = static_cast<unsigned char>(text[i]);
    out += (u < 0x20 || u == 0x7f) ? '?' : text[i];
  }
  if (cut) out += "...";
  return out;
}

std::string experiment_path(const wire::ExperimentId& id, std::string_view suffix) {
  return "/experiments/" + id.str() + std::string(suffix);
}

Status check_client_options(const ApiUrl& url, ClientOptions& o) {
  std::string source = "--ca-cert";
  if (o.ca_cert_path.empty()) {
    const char* env = std::getenv("ACTIVESENSE_CA_CERT");
    if (!env || !*env) return ok_status();
    // The environment may be set for other APIs than this one: it applies to https only.
    if (url.scheme != "https") return ok_status();
    o.ca_cert_path = env;
    source = "ACTIVESENSE_CA_CERT";
  }
  if (url.scheme != "https")
    return error_status(source + " is for an https:// API; " + url.text() + " is plain HTTP");
  std::error_code ec;
  if (!std::filesystem::is_regular_file(o.ca_cert_path, ec))
    return error_status(source + " " + printable(o.ca_cert_path, 300) + " is not a file");
  std::FILE* f = std::fopen(o.ca_cert_path.c_str(), "rb");
  if (!f) return error_status(source + " " + printable(o.ca_cert_path, 300) + " cannot be read");
  X509* cert = PEM_read_X509(f, nullptr, nullptr, nullptr);
  std::fclose(f);
  if (!cert) {
    // Else the failed read's errors stay in this thread's OpenSSL queue for its TLS calls.
    ERR_clear_error();
    return error_status(source + " " + printable(o.ca_cert_path, 300) +
                        " holds no PEM certificate (-----BEGIN CERTIFICATE----- ...)");
  }
  X509_free(cert);
  return ok_status();
}

ApiClient::ApiClient(ApiUrl url, ClientOptions options)
    : url_(std::move(url)),
      options_(options),
      http_(std::make_unique<httplib::Client>(url_.text())) {
  set_timeouts(*http_, options_.connect_timeout_s, options_.read_timeout_s);
  // Without it every keep-alive request waits ~40 ms for Nagle (platform notes).
  http_->set_tcp_nodelay(true);
  http_->set_keep_alive(true);
  http_->set_follow_location(false);
  if (!options_.bearer_token.empty()) http_->set_bearer_token_auth(options_.bearer_token.c_str());
  if (url_.scheme == "https") {
    http_->enable_server_certificate_verification(true);
    if (!options_.ca_cert_path.empty()) http_->set_ca_cert_path(options_.ca_cert_path.c_str());
  }
}

ApiClient::~ApiClient() = default;
ApiClient::ApiClient(ApiClient&&) noexcept = default;
ApiClient& ApiClient::operator=(ApiClient&&) noexcept = default;

Result<ApiAnswer> ApiClient::request(const std::string& method, const std::string& path,
                                     const std::string& json_body,
                                     const std::string& if_none_match) {
  using R = Result<ApiAnswer>;
  const std::string where = method + " " + url_.text() + kApiPrefix + printable(path, 200);
  httplib::Request req;
  req.method = method;
  req.path = kApiPrefix + path;
  req.headers.emplace("Accept", "application/json");
  if (!if_none_match.empty()) req.headers.emplace("If-None-Match", if_none_match);
  if (!json_body.empty()) {
    req.headers.emplace("Content-Type", "application/json");
    req.body = json_body;
  }
  std::string body;
  bool too_large = false;
  const std::size_t limit = options_.max_answer_bytes;
  req.response_handler = [&](const httplib::Response& r) {
    // A declared length beyond the bound is refused before a byte of it is read.
    const std::string length = r.get_header_value("Content-Length");
    if (!length.empty() && length.size() < 20 && std::strtoull(length.c_str(), nullptr, 10) > limit)
      too_large = true;
    return !too_large;
  };
  req.content_receiver = [&](const char* data, std::size_t n, std::uint64_t, std::uint64_t) {
    if (body.size() + n > limit) {
      too_large = true;
      return false;
    }
    body.append(data, n);
    return true;
  };
  httplib::Response res;
  httplib::Error err = httplib::Error::Success;
  bool sent = false;
  {
    const SigpipeHeld held;
    sent = http_->send(req, res, err);
  }
  last_connected_ =
      sent || (err != httplib::Error::Connection && err != httplib::Error::ConnectionTimeout);
  if (too_large)
    return R::failure(
        where + ": the answer is larger than " + std::to_string(limit) + " bytes (refused)",
        ErrorKind::kInternal);
  if (!sent) {
    switch (err) {
      case httplib::Error::Connection:
        return R::failure("cannot connect to the API at " + url_.text() +
                              " (connection refused or host unreachable): is activesense-api "
                              "running there? (--api URL or ACTIVESENSE_API)",
                          ErrorKind::kUnavailable);
      case httplib::Error::ConnectionTimeout:
        return R::failure("no connection to the API at " + url_.text() + " within " +
                              shown_seconds(options_.connect_timeout_s) + " s",
                          ErrorKind::kUnavailable);
      case httplib::Error::Read:
        return R::failure(
            where +
                ": no complete answer (the connection closed, or nothing came "
                "for the read timeout)" +
                (url_.scheme == "http" &&
                         answers_over_tls(url_, options_.connect_timeout_s, options_.read_timeout_s)
                     ? "; the server there speaks HTTPS (--tls-cert): use https://"
                     : ""),
            ErrorKind::kUnavailable);
      case httplib::Error::SSLServerVerification: {
        // cpp-httplib checks the host name after the chain: a chain that verified ("ok") with a
        // refused connection is a certificate for another name, which no --ca-cert mends.
        const long result = http_->get_openssl_verify_result();
        if (result == X509_V_OK)
          return R::failure("the API at " + url_.text() +
                                " presented a certificate that is not for host " + url_.host +
                                " (the chain verified; the name did not): connect by a name the "
                                "certificate lists",
                            ErrorKind::kUnavailable);
        return R::failure(
            "the API at " + url_.text() + " presented a certificate that does not verify (" +
                X509_verify_cert_error_string(result) +
                "): a server with a private or self-signed certificate needs --ca-cert PEM "
                "(or $ACTIVESENSE_CA_CERT) naming its CA",
            ErrorKind::kUnavailable);
      }
      case httplib::Error::SSLConnection:
        return R::failure("no TLS connection to the API at " + url_.text() +
                              " (the handshake failed; if it serves plain HTTP, use http://)",
                          ErrorKind::kUnavailable);
      case httplib::Error::SSLLoadingCerts:
        return R::failure("the CA certificates for " + url_.text() + " could not be loaded" +
                              (options_.ca_cert_path.empty()
                                   ? std::string(" (the system's)")
                                   : " from " + printable(options_.ca_cert_path, 300)),
                          ErrorKind::kInvalidArgument);
      case httplib::Error::Write:
        return R::failure(where + ": the request could not be sent", ErrorKind::kUnavailable);
      default:
        return R::failure(where + ": " + httplib::to_string(err), ErrorKind::kUnavailable);
    }
  }
  ApiAnswer answer{res.status, std::move(body), res.get_header_value("Content-Type"),
                   res.get_header_value("ETag"), res.get_header_value("Location"),
                   res.get_header_value("X-Policy-Signature")};
  if ((answer.status >= 200 && answer.status < 300) ||
      (answer.status == 304 && !if_none_match.empty()))
    return answer;
  const ErrorKind kind = kind_of_status(answer.status);
  std::string retry;
  if (const std::string after = res.get_header_value("Retry-After"); !after.empty())
    retry = " (retry after " + printable(after, 16) + " s)";
  const auto j = nlohmann::json::parse(answer.body, nullptr, false);
  if (j.is_object() && j.contains("error_code") && j["error_code"].is_string() &&
      looks_like_error_code(j["error_code"].get<std::string>())) {
    const std::string message =
        j.contains("message") && j["message"].is_string() ? j["message"].get<std::string>() : "";
    // What to do about a refused token, said where the user reads it.
    const std::string hint =
        answer.status == 401
            ? options_.bearer_token.empty()
                  ? " (no token was sent: --token, --token-file, $ACTIVESENSE_TOKEN or " +
                        std::string(kDefaultTokenFile) + ")"
                  : " (the token sent was refused: see `activesense-api token list`)"
            : "";
    return R::failure(j["error_code"].get<std::string>() + ": " + printable(message) + retry + hint,
                      kind);
  }
  const std::string shown =
      answer.body.empty() ? "(no body)" : "'" + printable(answer.body, 200) + "'";
  return R::failure(where + ": HTTP " + std::to_string(answer.status) + " " + shown + retry, kind);
}

Result<nlohmann::json> ApiClient::get_json(const std::string& path) {
  auto answer = request("GET", path);
  if (!answer) return answer.error_value();
  auto j = nlohmann::json::parse(answer->body, nullptr, false);
  if (j.is_discarded())
    return Result<nlohmann::json>::failure(
        "GET " + url_.text() + kApiPrefix + printable(path, 200) +
            ": the answer is not JSON (content type '" + printable(answer->content_type, 80) +
            "'): '" + printable(answer->body, 120) + "'",
        ErrorKind::kInternal);
  return j;
}

Result<nlohmann::json> ApiClient::post_json(const std::string& path, const nlohmann::json& body,
                                            int* status) {
  auto answer = request("POST", path, body.is_null() ? std::string() : body.dump());
  if (!answer) return answer.error_value();
  if (status) *status = answer->status;
  if (answer->body.empty()) return nlohmann::json::object();
  auto j = nlohmann::json::parse(answer->body, nullptr, false);
  if (j.is_discarded())
    return Result<nlohmann::json>::failure(
        "POST " + url_.text() + kApiPrefix + printable(path, 200) + ": the answer is not JSON: '" +
            printable(answer->body, 120) + "'",
        ErrorKind::kInternal);
  return j;
}

Result<nlohmann::json> ApiClient::delete_json(const std::string& path) {
  auto answer = request("DELETE", path);
  if (!answer) return answer.error_value();
  if (answer->body.empty()) return nlohmann::json::object();
  auto j = nlohmann::json::parse(answer->body, nullptr, false);
  if (j.is_discarded()) return nlohmann::json::object();  // a 2xx is the answer that matters
  return j;
}

Result<nlohmann::json> ApiClient::get_all_pages(const std::string& path, const std::string& query,
                                                const std::string& items_key, std::size_t max_items,
                                                std::size_t page_size) {
  using R = Result<nlohmann::json>;
  nlohmann::json items = nlohmann::json::array();
  std::set<std::string> seen_tokens;
  std::string token;
  while (items.size() < max_items) {
    const std::size_t want = std::min(page_size, max_items - items.size());
    std::string q = query;
    if (!q.empty()) q += '&';
    q += "max_results=" + std::to_string(want);
    if (!token.empty()) q += "&page_token=" + url_encode(token);
    auto page = get_json(path + "?" + q);
    if (!page) return page.error_value();
    if (!page->is_object() || !page->contains(items_key) || !(*page)[items_key].is_array())
      return R::failure("GET " + url_.text() + kApiPrefix + path + ": the answer has no array '" +
                            items_key + "'",
                        ErrorKind::kInternal);
    for (auto& item : (*page)[items_key]) {
      if (items.size() >= max_items) break;
      items.push_back(std::move(item));
    }
    const auto next = page->find("next_page_token");
    if (next == page->end() || next->is_null() ||
        (next->is_string() && next->get<std::string>().empty()))
      break;
    if (!next->is_string())
      return R::failure(
          "GET " + url_.text() + kApiPrefix + path + ": next_page_token is not a string",
          ErrorKind::kInternal);
    token = next->get<std::string>();
    // A server that hands out a token twice would have us loop for ever.
    if (!seen_tokens.insert(token).second)
      return R::failure("GET " + url_.text() + kApiPrefix + path +
                            ": the API repeated a next_page_token (the listing does not end)",
                        ErrorKind::kInternal);
  }
  return items;
}

}  // namespace activesense::cli
