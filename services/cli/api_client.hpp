// The command line's HTTP client of activesense-api (/api/v1): a validated base URL, bounded
// timeouts and answer sizes, and every way a request can go wrong turned into an error value a
// user can act on — the API's own `{error_code, message}` as "ERROR_CODE: message", a refused
// connection naming the URL, a non-JSON or oversized answer named as such. Text from the server is
// stripped of control characters before it can reach a terminal.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

#include "status/result.hpp"
#include "wire/experiment_id.hpp"

namespace httplib {
class Client;
}

namespace activesense::cli {

inline constexpr const char* kDefaultApiUrl = "http://127.0.0.1:8080";

// http://HOST[:PORT] with an optional trailing '/': a DNS name, an IPv4 address or a bracketed
// IPv6 address; no user, path, query or fragment (the API lives at the root, /api/v1).
struct ApiUrl {
  std::string scheme;  // http or https
  std::string host;    // as typed ([::1] keeps its brackets)
  int port = 0;
  std::string text() const { return scheme + "://" + host + ":" + std::to_string(port); }
};
// `source` names where the text came from ("--api", "ACTIVESENSE_API") for the message.
Result<ApiUrl> parse_api_url(std::string_view text, std::string_view source);
// --api when given, else $ACTIVESENSE_API when set and non-empty, else kDefaultApiUrl.
Result<ApiUrl> resolve_api_url(const std::string* flag_value);

inline constexpr const char* kDefaultTokenFile = "results/cluster/token";

// The bearer token requests carry: --token, else --token-file, else $ACTIVESENSE_TOKEN, else
// $ACTIVESENSE_TOKEN_FILE, else kDefaultTokenFile (the write token scripts/run leaves, relative
// to the working directory) when it exists; "" when there is none (the API then answers 401). A
// token is 1 to 1024 visible ASCII characters (no space, no control character: it goes into a
// header); a file holds one, surrounding whitespace ignored, at most 4 KiB.
Result<std::string> resolve_token(const std::string* token_flag, const std::string* file_flag);

struct ClientOptions {
  std::string bearer_token;  // sent as Authorization: Bearer when not empty
  // https:// only: the CA certificate(s) (PEM) the server's certificate must chain to, for a
  // private CA; empty: $ACTIVESENSE_CA_CERT when set, else the system's CAs. The server is always
  // verified (its chain and its name): there is no option to skip that.
  std::string ca_cert_path;
  double connect_timeout_s = 5.0;
  double read_timeout_s = 30.0;  // per read: a server that stops answering mid-way ends the call
  std::size_t max_answer_bytes = std::size_t{64} << 20;  // after decompression
};

struct ApiAnswer {
  int status = 0;
  std::string body;
  std::string content_type;
  std::string etag;
  std::string location;
  std::string policy_signature;  // X-Policy-Signature (policy routes)
};

// The options checked against the URL before a request: --ca-cert (or $ACTIVESENSE_CA_CERT,
// resolved into `o`) with an https:// URL only, a readable file of PEM certificates.
Status check_client_options(const ApiUrl& url, ClientOptions& o);

inline constexpr const char* kCaCertHelp =
    "  --ca-cert PEM      for an https:// API: the CA certificate its certificate is verified\n"
    "                     against (default: $ACTIVESENSE_CA_CERT, else the system's CAs)\n";

// Percent-encodes a query parameter's value (unreserved characters kept).
std::string url_encode(std::string_view value);
// The text made safe for a terminal: control characters and DEL become '?', at most `max_bytes`
// (cut on a UTF-8 boundary, "..." appended).
std::string printable(std::string_view text, std::size_t max_bytes = 2000);
// "/experiments/ID" + suffix: the only way an id enters a path, so only a parsed id does.
std::string experiment_path(const wire::ExperimentId& id, std::string_view suffix = "");

class ApiClient {
 public:
  explicit ApiClient(ApiUrl url, ClientOptions options = {});
  ~ApiClient();
  ApiClient(ApiClient&&) noexcept;
  ApiClient& operator=(ApiClient&&) noexcept;

  const ApiUrl& url() const { return url_; }
  // False when the last request failed before a connection existed (refused, unreachable,
  // connect timeout): nothing reached the server, so a retry cannot repeat anything — and is
  // pointless soon after.
  bool last_request_connected() const { return last_connected_; }

  // `path` is below /api/v1 and starts with '/'. A 2xx answer is the value; anything else an
  // error: kInvalidArgument (400, 413, 415), kNotFound (404), kConflict (409), kUnavailable
  // (no connection, timeouts, 429, 503), kInternal (other codes, bad answers).
  // With `if_none_match` (an ETag), a 304 answer is a value too (status 304, no body).
  Result<ApiAnswer> request(const std::string& method, const std::string& path,
                            const std::string& json_body = "",
                            const std::string& if_none_match = "");
  // The same, the 2xx answer's body parsed as JSON (an error when it is not JSON).
  Result<nlohmann::json> get_json(const std::string& path);
  Result<nlohmann::json> post_json(const std::string& path, const nlohmann::json& body,
                                   int* status = nullptr);
  Result<nlohmann::json> delete_json(const std::string& path);
  // GET of a list route, following next_page_token until the last page or `max_items` items:
  // the items of every page under `items_key`, in order. `query` is "k=v&..." (encoded) or "".
  Result<nlohmann::json> get_all_pages(const std::string& path, const std::string& query,
                                       const std::string& items_key, std::size_t max_items,
                                       std::size_t page_size);

 private:
  ApiUrl url_;
  ClientOptions options_;
  std::unique_ptr<httplib::Client> http_;
  bool last_connected_ = true;
};

}  // namespace activesense::cli
