// The HTTP routes of activesense-api; see server.hpp.
#include "server.hpp"

#include <openssl/err.h>
#include <openssl/pem.h>
#include <openssl/x509.h>
#include <sys/socket.h>

#include <atomic>
#include <charconv>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <ctime>
#include <deque>
#include <filesystem>
#include <iostream>
#include <memory>
#include <mutex>
#include <unordered_map>
#include <vector>

#include "access_tokens.hpp"
#include "crypto.hpp"
#include "page_token.hpp"
#include "submission.hpp"
#include "wire/experiment_id.hpp"

namespace activesense::api {
namespace {

using Json = nlohmann::json;
using Clock = std::chrono::steady_clock;

// JSON out: invalid UTF-8 (which no accepted input carries, but a learner's text might) is
// replaced rather than thrown.
std::string dump(const Json& j) { return j.dump(-1, ' ', false, Json::error_handler_t::replace); }

// ---- the bounded task queue ----
// httplib hands each accepted connection to the queue as a closure that serves it. Up to
// `threads` run at once and `max_queue` more wait; a connection beyond that is served by the
// shedding thread, whose requests the pre-routing handler answers 503 at once (the closure must
// run: it owns the socket).
thread_local bool tl_shedding = false;

class BoundedQueue : public httplib::TaskQueue {
 public:
  BoundedQueue(int threads, int max_queue) : capacity_(threads + max_queue) {
    for (int i = 0; i < threads; ++i) workers_.emplace_back([this] { work(jobs_, false); });
    shedder_ = std::thread([this] { work(shed_, true); });
  }
  void enqueue(std::function<void()> fn) override {
    {
      std::lock_guard lock(mutex_);
      if (in_flight_ < capacity_) {
        ++in_flight_;
        jobs_.push_back(std::move(fn));
      } else {
        shed_.push_back(std::move(fn));
      }
    }
    wake_.notify_all();
  }
  void shutdown() override {
    {
      std::lock_guard lock(mutex_);
      closing_ = true;
    }
    wake_.notify_all();
    for (auto& t : workers_) t.join();
    shedder_.join();
  }

 private:
  void work(std::deque<std::function<void()>>& queue, bool shedding) {
    tl_shedding = shedding;
    for (;;) {
      std::function<void()> fn;
      {
        std::unique_lock lock(mutex_);
        wake_.wait(lock, [&] { return !queue.empty() || closing_; });
        if (queue.empty()) return;
        fn = std::move(queue.front());
        queue.pop_front();
      }
      fn();
      if (!shedding) {
        std::lock_guard lock(mutex_);
        --in_flight_;
      }
    }
  }
  const int capacity_;
  int in_flight_ = 0;
  bool closing_ = false;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<std::function<void()>> jobs_, shed_;
  std::vector<std::thread> workers_;
  std::thread shedder_;
};

// The id of the token the pre-routing handler accepted for this thread's request ("" for an open
// route): pre-routing and the handler run on one thread, one request after the other.
thread_local std::string tl_token_id;

// ---- the per-token request rate ----
// A token bucket per token id: `burst` requests at once, refilled at `rate_per_s`. Only ids that
// authenticated get a bucket, so the map is bounded by the tokens table.
class TokenBuckets {
 public:
  TokenBuckets(double rate_per_s, double burst) : rate_(rate_per_s), burst_(std::max(1.0, burst)) {}
  // 0 when the request may go, else the seconds until it could (for Retry-After).
  double take(const std::string& id, Clock::time_point now) {
    if (rate_ <= 0) return 0;
    std::lock_guard lock(mutex_);
    auto [it, fresh] = buckets_.try_emplace(id, Bucket{burst_, now});
    Bucket& b = it->second;
    if (!fresh) {
      b.tokens =
          std::min(burst_, b.tokens + rate_ * std::chrono::duration<double>(now - b.last).count());
      b.last = now;
    }
    if (b.tokens >= 1) {
      b.tokens -= 1;
      return 0;
    }
    return (1 - b.tokens) / rate_;
  }

 private:
  struct Bucket {
    double tokens;
    Clock::time_point last;
  };
  const double rate_, burst_;
  std::mutex mutex_;
  std::unordered_map<std::string, Bucket> buckets_;
};

// ---- routes ----
enum class RouteId {
  kExperiments,
  kExperiment,
  kStop,
  kBatches,
  kEvaluations,
  kPolicies,
  kPolicy,
  kWarmStart,
  kWorkers,
  kHealth,
  kVersion,
  kMetrics,
  kDashboard,
  kDashboardFile,
};

struct Route {
  RouteId id;
  std::string pattern;  // as metrics label it
  std::vector<std::string> segments;
  std::vector<std::string> methods;
};

std::vector<std::string> split_path(const std::string& path) {
  std::vector<std::string> out;
  std::size_t start = 1;
  if (path.empty() || path[0] != '/') return {"\x01"};  // matches nothing
  for (;;) {
    const std::size_t slash = path.find('/', start);
    out.push_back(path.substr(start, slash - start));
    if (slash == std::string::npos) break;
    start = slash + 1;
  }
  return out;
}

std::vector<Route> make_routes() {
  std::vector<Route> routes;
  const auto add = [&](RouteId id, const std::string& pattern, std::vector<std::string> methods) {
    routes.push_back({id, pattern, split_path(pattern), std::move(methods)});
  };
  const std::vector<std::string> get = {"GET", "HEAD"};
  add(RouteId::kExperiments, "/api/v1/experiments", {"GET", "HEAD", "POST"});
  add(RouteId::kExperiment, "/api/v1/experiments/{id}", {"GET", "HEAD", "DELETE"});
  add(RouteId::kStop, "/api/v1/experiments/{id}/stop", {"POST"});
  add(RouteId::kBatches, "/api/v1/experiments/{id}/batches", get);
  add(RouteId::kEvaluations, "/api/v1/experiments/{id}/evaluations", get);
  add(RouteId::kPolicies, "/api/v1/experiments/{id}/policies", get);
  add(RouteId::kPolicy, "/api/v1/experiments/{id}/policies/{version}", get);
  add(RouteId::kWarmStart, "/api/v1/experiments/{id}/warm-start", get);
  add(RouteId::kWorkers, "/api/v1/workers", get);
  add(RouteId::kDashboard, "/", get);
  add(RouteId::kDashboardFile, "/dashboard/{file}", get);
  for (const char* prefix : {"", "/api/v1"}) {
    add(RouteId::kHealth, std::string(prefix) + "/healthz", get);
    add(RouteId::kVersion, std::string(prefix) + "/version", get);
    add(RouteId::kMetrics, std::string(prefix) + "/metrics", get);
  }
  return routes;
}

struct Match {
  const Route* route = nullptr;
  std::vector<std::string> captures;
};

Match match(const std::vector<Route>& routes, const std::string& path) {
  const auto parts = split_path(path);
  for (const Route& r : routes) {
    if (r.segments.size() != parts.size()) continue;
    Match m{&r, {}};
    bool ok = true;
    for (std::size_t i = 0; i < parts.size() && ok; ++i) {
      if (!r.segments[i].empty() && r.segments[i].front() == '{')
        ok = !parts[i].empty(), m.captures.push_back(parts[i]);
      else
        ok = r.segments[i] == parts[i];
    }
    if (ok) return m;
  }
  return {};
}

std::string join(const std::vector<std::string>& v) {
  std::string out;
  for (const auto& s : v) out += (out.empty() ? "" : ", ") + s;
  return out;
}

// A path as one line of a log: control characters and DEL as '?', at most 200 bytes.
std::string loggable(const std::string& path) {
  std::string out = path.substr(0, 200);
  for (char& c : out)
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) c = '?';
  return out;
}

// ---- answers ----
void answer_json(httplib::Response& res, int status, const Json& body) {
  res.status = status;
  res.set_content(dump(body), "application/json");
}

void answer_error(httplib::Response& res, int status, const std::string& code,
                  const std::string& message) {
  answer_json(res, status, Json{{"error_code", code}, {"message", message}});
}

// A Result's error as its HTTP answer.
void answer_error(httplib::Response& res, const Error& e) {
  switch (e.kind) {
    case ErrorKind::kInvalidArgument:
      return answer_error(res, 400, "INVALID_PARAMETER_VALUE", e.message);
    case ErrorKind::kNotFound:
      return answer_error(res, 404, "RESOURCE_DOES_NOT_EXIST", e.message);
    case ErrorKind::kConflict:
      return answer_error(res, 409, "RESOURCE_CONFLICT", e.message);
    case ErrorKind::kUnavailable:
      res.set_header("Retry-After", "1");
      return answer_error(res, 503, "TEMPORARILY_UNAVAILABLE", e.message);
    case ErrorKind::kInternal:
      return answer_error(res, 500, "INTERNAL_ERROR", "internal error; see the API's log");
  }
}

// An id from the path, quoted in messages only up to a bound.
std::string shown(const std::string& s) {
  return "'" + (s.size() > 64 ? s.substr(0, 64) + "..." : s) + "'";
}

Json optional_text(const std::optional<std::string>& s) { return s ? Json(*s) : Json(nullptr); }

// An experiment's answer as text. The stored configuration is this API's own compact dump
// (submission.cpp), so it is spliced in as it is: parsing and dumping 5 kB of configuration on
// every status read made the read a quarter as fast as serving the same bytes (scripts/bench_api).
std::string experiment_text(const ExperimentRow& r) {
  std::string text = dump(Json{{"id", r.id},
                               {"name", r.name},
                               {"state", std::string(wire::state_name(r.state))},
                               {"phase", r.phase},
                               {"progress",
                                {{"batches_done", r.batches_done},
                                 {"batches_total", r.batches_total},
                                 {"phase_episodes_done", r.phase_episodes_done},
                                 {"phase_episodes_total", r.phase_episodes_total},
                                 {"episodes_stored", r.episodes_stored},
                                 {"rejected_samples", r.rejected_samples},
                                 {"unordered_samples", r.unordered_samples}}},
                               {"attempts", r.attempts},
                               {"max_attempts", r.max_attempts},
                               {"learner_id", r.learner_id},
                               {"error", r.error},
                               {"created_at", r.created_at},
                               {"started_at", optional_text(r.started_at)},
                               {"finished_at", optional_text(r.finished_at)},
                               {"submission_id", optional_text(r.submission_id)}});
  text.pop_back();  // the closing brace
  text += ",\"config\":";
  text += r.config_json.empty() ? "null" : r.config_json;
  text += '}';
  return text;
}

void answer_experiment(httplib::Response& res, int status, const ExperimentRow& r) {
  res.status = status;
  res.set_content(experiment_text(r), "application/json");
}

// A strictly decimal integer query value in [lo, hi].
Result<std::int64_t> query_integer(const std::string& name, const std::string& text,
                                   std::int64_t lo, std::int64_t hi) {
  std::int64_t v = 0;
  const char* end = text.data() + text.size();
  auto [ptr, ec] = std::from_chars(text.data(), end, v);
  const bool digits = !text.empty() && text.size() <= 19 &&
                      text.find_first_not_of("0123456789") == std::string::npos;
  if (!digits || ec != std::errc() || ptr != end || v < lo || v > hi)
    return Result<std::int64_t>::failure(name + " must be a whole number from " +
                                         std::to_string(lo) + " to " + std::to_string(hi) +
                                         ", got " + shown(text));
  return v;
}

bool is_json_content_type(const std::string& value) {
  std::string v = value.substr(0, value.find(';'));
  while (!v.empty() && v.back() == ' ') v.pop_back();
  for (char& c : v) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return v == "application/json";
}

// If-None-Match against a strong ETag (weak comparison, as RFC 9110 says for this header).
bool none_match(const std::string& header, const std::string& etag) {
  std::size_t i = 0;
  while (i < header.size()) {
    while (i < header.size() && (header[i] == ' ' || header[i] == ',')) ++i;
    std::size_t j = header.find(',', i);
    if (j == std::string::npos) j = header.size();
    std::string tag = header.substr(i, j - i);
    while (!tag.empty() && tag.back() == ' ') tag.pop_back();
    if (tag == "*") return true;
    if (tag.rfind("W/", 0) == 0) tag = tag.substr(2);
    if (tag == etag) return true;
    i = j;
  }
  return false;
}

std::unique_ptr<httplib::Server> make_server(const ServerOptions& o) {
  if (o.tls_cert_path.empty()) return std::make_unique<httplib::Server>();
  return std::make_unique<httplib::SSLServer>(o.tls_cert_path.c_str(), o.tls_key_path.c_str());
}

}  // namespace

namespace {

// An ASN.1 time as ISO 8601 UTC ("2026-12-24T01:02:03Z"), or "an unreadable time".
std::string iso_time(const ASN1_TIME* t) {
  std::tm tm{};
  if (!t || ASN1_TIME_to_tm(t, &tm) != 1) return "an unreadable time";
  char text[32];
  std::strftime(text, sizeof text, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return text;
}

}  // namespace

Result<TlsFilesCheck> check_tls_files(const std::string& cert_path, const std::string& key_path) {
  using R = Result<TlsFilesCheck>;
  // A failed call below leaves errors in this thread's OpenSSL queue, where a later TLS call's
  // SSL_get_error would read them as its own: what this check adds is taken back on every return.
  struct OpenSslErrorScope {
    OpenSslErrorScope() { ERR_set_mark(); }
    ~OpenSslErrorScope() { ERR_pop_to_mark(); }
  } errors;
  const auto open_pem = [](const std::string& path, const char* flag) -> Result<std::FILE*> {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec))
      return Result<std::FILE*>::failure(std::string(flag) + " " + path + " is not a file");
    std::FILE* f = std::fopen(path.c_str(), "rb");
    if (!f) return Result<std::FILE*>::failure(std::string(flag) + " " + path + " cannot be read");
    return f;
  };
  auto cf = open_pem(cert_path, "--tls-cert");
  if (!cf) return cf.error_value();
  using X509Ptr = std::unique_ptr<X509, decltype(&X509_free)>;
  X509Ptr cert(PEM_read_X509(cf.value(), nullptr, nullptr, nullptr), &X509_free);
  std::fclose(cf.value());
  if (!cert)
    return R::failure("--tls-cert " + cert_path +
                      " holds no PEM certificate (-----BEGIN CERTIFICATE----- ...)");
  auto kf = open_pem(key_path, "--tls-key");
  if (!kf) return kf.error_value();
  // No password callback that could prompt: an encrypted key is refused.
  std::unique_ptr<EVP_PKEY, decltype(&EVP_PKEY_free)> key(
      PEM_read_PrivateKey(
          kf.value(), nullptr, [](char*, int, int, void*) { return 0; }, nullptr),
      &EVP_PKEY_free);
  std::fclose(kf.value());
  if (!key)
    return R::failure("--tls-key " + key_path +
                      " holds no unencrypted PEM private key (-----BEGIN PRIVATE KEY----- ...)");
  if (X509_check_private_key(cert.get(), key.get()) != 1)
    return R::failure("--tls-key " + key_path + " is not the key of the certificate in " +
                      cert_path);
  // The server's own certificate (the file's first) against the clock. Expired: refused, since
  // every client that verifies the server (the CLI always does) refuses it from now on, and an
  // API that started would look healthy while no such client could reach it; only a new
  // certificate mends that. Not yet valid: a warning, since it mends itself at its start (a
  // certificate issued ahead, or this host's clock seconds behind the issuer's).
  const ASN1_TIME* not_before = X509_get0_notBefore(cert.get());
  const ASN1_TIME* not_after = X509_get0_notAfter(cert.get());
  const int after = X509_cmp_current_time(not_after), before = X509_cmp_current_time(not_before);
  if (after == 0 || before == 0)
    return R::failure("--tls-cert " + cert_path + " has an unreadable validity period");
  if (after < 0)
    return R::failure("--tls-cert " + cert_path + " expired at " + iso_time(not_after) +
                      " (valid from " + iso_time(not_before) +
                      "): clients that verify the server refuse it; serve a renewed certificate");
  TlsFilesCheck check;
  if (before > 0)
    check.warning = "--tls-cert " + cert_path + " is not valid before " + iso_time(not_before) +
                    ": clients that verify the server refuse it until then (is this host's "
                    "clock right?)";
  return check;
}

struct ApiServer::Impl {
  ServerOptions options;
  ResultsDb& db;
  Metrics& metrics;
  ServerHooks hooks;
  std::vector<Route> routes = make_routes();
  // An SSLServer for HTTPS: the same class to every use below.
  std::unique_ptr<httplib::Server> server = make_server(options);
  httplib::Server& http = *server;
  std::thread listener;
  std::atomic<bool> listen_returned{false};
  int listening_fd = -1;  // the bound socket, set while binding
  TokenBuckets buckets;
  std::mutex signatures_mutex;
  std::unordered_map<std::string, std::string> signatures;  // policy sha256 (hex) -> signature line

  Impl(ServerOptions o, ResultsDb& d, Metrics& m, ServerHooks h)
      : options(std::move(o)),
        db(d),
        metrics(m),
        hooks(std::move(h)),
        buckets(options.token_rate_per_s, options.token_burst) {}

  bool open_route(RouteId id) const {
    return id == RouteId::kHealth || id == RouteId::kVersion || id == RouteId::kDashboard ||
           id == RouteId::kDashboardFile ||
           (id == RouteId::kMetrics && !options.metrics_need_token);
  }

  struct Refusal {
    int status = 0;
    std::string code, message;
  };
  // The request's bearer token checked against the tokens table and the method's scope: nothing
  // when it may go on (tl_token_id set), else the answer. Unknown ids and wrong secrets get one
  // message, so an answer never tells which ids exist.
  std::optional<Refusal> authenticate(const httplib::Request& req) {
    const auto unauthenticated = [](std::string message) {
      return Refusal{401, "UNAUTHENTICATED", std::move(message)};
    };
    const std::size_t n = req.get_header_value_count("Authorization");
    if (n == 0)
      return unauthenticated(
          "this route needs a bearer token (Authorization: Bearer as_...); "
          "an operator makes one with `activesense-api token create`");
    if (n > 1) return unauthenticated("the request has more than one Authorization header");
    const std::string header = req.get_header_value("Authorization");
    // The scheme is case-insensitive (RFC 9110 11.1); one space, then the token.
    std::string scheme = header.substr(0, 7);
    for (char& c : scheme) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    if (scheme != "bearer ")
      return unauthenticated("the Authorization header must be 'Bearer TOKEN'");
    const auto parts = parse_token(std::string_view(header).substr(7));
    if (!parts)
      return unauthenticated("the bearer token is malformed (a token is as_<12 hex>_<64 hex>)");
    auto row = db.token(parts->id);
    if (!row) return Refusal{503, "TEMPORARILY_UNAVAILABLE", "the tokens cannot be read now"};
    if (!row.value() || !same_mac(row.value()->hash, token_hash(options.token_key, parts->secret)))
      return unauthenticated("the bearer token is not valid");
    const TokenRow& t = *row.value();
    if (t.revoked_at) return unauthenticated("token " + t.id + " was revoked at " + *t.revoked_at);
    const auto now_s = std::chrono::duration_cast<std::chrono::seconds>(
                           std::chrono::system_clock::now().time_since_epoch())
                           .count();
    if (t.expires_at_s && now_s >= *t.expires_at_s)
      return unauthenticated("token " + t.id + " has expired");
    tl_token_id = t.id;
    const bool writes = req.method == "POST" || req.method == "DELETE";
    if (writes && t.scope != "write")
      return Refusal{403, "FORBIDDEN",
                     "token " + t.id + " has scope " + t.scope + "; " + req.method +
                         " needs a token of scope write"};
    return std::nullopt;
  }

  void record(const std::string& route, const httplib::Request& req, int status,
              Clock::time_point start) {
    metrics.record_request(route, req.method, status,
                           std::chrono::duration<double>(Clock::now() - start).count());
  }

  // Before the body is read: route, method, queue, transfer and content checks.
  httplib::Server::HandlerResponse pre_route(const httplib::Request& req, httplib::Response& res) {
    const auto start = Clock::now();
    tl_token_id.clear();
    const Match m = match(routes, req.path);
    const std::string label = m.route ? m.route->pattern : "unmatched";
    const auto refuse = [&](int status, const std::string& code, const std::string& message) {
      answer_error(res, status, code, message);
      // The body, if any, was not read: the connection cannot carry another request.
      if (req.has_header("Content-Length") || req.has_header("Transfer-Encoding"))
        res.set_header("Connection", "close");
      record(label, req, status, start);
      return httplib::Server::HandlerResponse::Handled;
    };
    if (tl_shedding) {
      res.set_header("Retry-After", "1");
      res.set_header("Connection", "close");
      return refuse(503, "TEMPORARILY_UNAVAILABLE",
                    "the API is at its limit of " +
                        std::to_string(options.threads + options.max_queue) +
                        " connections; retry later");
    }
    {
      std::size_t header_bytes = 0;
      for (const auto& [name, value] : req.headers) header_bytes += name.size() + value.size() + 4;
      if (header_bytes > options.max_header_bytes) {
        res.set_header("Connection", "close");
        return refuse(431, "REQUEST_LIMIT_EXCEEDED",
                      "the request's header fields are " + std::to_string(header_bytes) +
                          " bytes, over the limit of " + std::to_string(options.max_header_bytes));
      }
    }
    // Two lengths make the body's end ambiguous (RFC 9112 6.3): a proxy and the API could split
    // the stream differently (request smuggling). httplib reads the first; refuse them all.
    if (req.get_header_value_count("Content-Length") > 1)
      return refuse(400, "MALFORMED_REQUEST", "the request has more than one Content-Length");
    if (!m.route)
      return refuse(404, "ENDPOINT_NOT_FOUND",
                    "no route " + shown(req.path) +
                        "; the API's routes are under /api/v1, the dashboard is at /");
    const auto& allowed = m.route->methods;
    if (std::find(allowed.begin(), allowed.end(), req.method) == allowed.end()) {
      res.set_header("Allow", join(allowed));
      return refuse(405, "METHOD_NOT_ALLOWED",
                    req.method + " is not allowed on " + m.route->pattern +
                        " (allowed: " + join(allowed) + ")");
    }
    if (!open_route(m.route->id)) {
      if (auto refusal = authenticate(req)) {
        if (refusal->status == 401)
          res.set_header("WWW-Authenticate",
                         req.has_header("Authorization")
                             ? R"(Bearer realm="activesense", error="invalid_token")"
                             : R"(Bearer realm="activesense")");
        if (refusal->status == 503) res.set_header("Retry-After", "1");
        if (refusal->status == 403)
          std::cerr << "activesense-api: token " << tl_token_id << " refused " << req.method << ' '
                    << m.route->pattern << ": scope read\n";
        return refuse(refusal->status, refusal->code, refusal->message);
      }
      if (const double wait_s = buckets.take(tl_token_id, start); wait_s > 0) {
        res.set_header("Retry-After", std::to_string(static_cast<long>(std::ceil(wait_s))));
        return refuse(429, "REQUEST_LIMIT_EXCEEDED",
                      "token " + tl_token_id + " is over its limit of " +
                          std::to_string(options.token_rate_per_s) + " requests per second");
      }
    }
    // A POST's chunked body is drained (bounded) by the content reader in start() and then refused;
    // any other method's is refused unread.
    if (req.has_header("Transfer-Encoding") && req.method != "POST")
      return refuse(411, "MALFORMED_REQUEST",
                    "request bodies with Transfer-Encoding (" +
                        shown(req.get_header_value("Transfer-Encoding")) +
                        ") are not accepted; send Content-Length, at most " +
                        std::to_string(options.max_body_bytes) + " bytes");
    if (req.has_header("Content-Encoding"))
      return refuse(415, "MALFORMED_REQUEST",
                    "request bodies with Content-Encoding (" +
                        shown(req.get_header_value("Content-Encoding")) +
                        ") are not accepted; send the JSON as it is");
    const std::string length = req.get_header_value("Content-Length");
    if (!length.empty()) {
      auto n = query_integer("Content-Length", length, 0, std::int64_t{1} << 62);
      if (!n) return refuse(400, "MALFORMED_REQUEST", n.error());
      // Up to a bound httplib reads and drops an oversized body and answers 413 itself (the
      // client, still writing, then reads the answer); beyond it the connection is not worth
      // draining and is refused here, unread.
      if (static_cast<std::uint64_t>(n.value()) > 16 * options.max_body_bytes)
        return refuse(413, "REQUEST_LIMIT_EXCEEDED",
                      "the request body of " + length + " bytes is over the limit of " +
                          std::to_string(options.max_body_bytes) + " bytes");
      if (n.value() > 0 && !is_json_content_type(req.get_header_value("Content-Type")))
        return refuse(415, "UNSUPPORTED_MEDIA_TYPE",
                      "the request body must have Content-Type application/json, got " +
                          shown(req.get_header_value("Content-Type")));
    }
    if (m.route->id == RouteId::kExperiments && req.method == "POST" && length.empty() &&
        !req.has_header("Transfer-Encoding"))
      return refuse(411, "MALFORMED_REQUEST",
                    "POST /api/v1/experiments needs a JSON body with Content-Length");
    // A request with neither Content-Length nor Transfer-Encoding has no body (RFC 9112 6.3);
    // httplib 0.11.4 would wait for the connection to close instead. The request is process_
    // request's own non-const local, so writing this header is defined.
    if (req.method == "POST" && length.empty() && !req.has_header("Transfer-Encoding"))
      const_cast<httplib::Request&>(req).set_header("Content-Length", "0");
    return httplib::Server::HandlerResponse::Unhandled;
  }

  // Every route's handler: matched again (cheap: no regex), then dispatched.
  // A POST's body, read by httplib's content reader: at most max_body_bytes kept, up to 16 times
  // that drained (so that the client, still writing, reads the answer), beyond that refused.
  void handle_post(const httplib::Request& req, httplib::Response& res,
                   const httplib::ContentReader& read) {
    const auto start = Clock::now();
    std::string body;
    std::size_t total = 0;
    const bool read_all = read([&](const char* data, std::size_t n) {
      total += n;
      if (total > 16 * options.max_body_bytes) return false;
      if (total <= options.max_body_bytes) body.append(data, n);
      return true;
    });
    const Match m = match(routes, req.path);
    const std::string label = m.route ? m.route->pattern : "unmatched";
    if (!read_all) res.set_header("Connection", "close");
    if (req.has_header("Transfer-Encoding")) {
      answer_error(res, 411, "MALFORMED_REQUEST",
                   "request bodies with Transfer-Encoding (" +
                       shown(req.get_header_value("Transfer-Encoding")) +
                       ") are not accepted; send Content-Length, at most " +
                       std::to_string(options.max_body_bytes) + " bytes");
      return record(label, req, res.status, start);
    }
    if (!read_all || total > options.max_body_bytes) {
      if (res.status == 400)
        answer_error(res, 400, "MALFORMED_REQUEST", "the request body could not be read");
      else
        answer_error(res, 413, "REQUEST_LIMIT_EXCEEDED",
                     "the request body is over the limit of " +
                         std::to_string(options.max_body_bytes) + " bytes");
      return record(label, req, res.status, start);
    }
    handle(req, res, body, start);
  }

  void handle(const httplib::Request& req, httplib::Response& res, const std::string& body,
              Clock::time_point start) {
    const Match m = match(routes, req.path);
    if (!m.route) {
      answer_error(res, 404, "ENDPOINT_NOT_FOUND", "no route " + shown(req.path));
      return record("unmatched", req, res.status, start);
    }
    // Unknown query parameters are refused like unknown fields.
    const std::vector<std::string> known = allowed_params(m.route->id);
    for (const auto& [key, value] : req.params) {
      if (std::find(known.begin(), known.end(), key) == known.end()) {
        answer_error(res, 400, "INVALID_PARAMETER_VALUE",
                     "unknown query parameter " + shown(key) +
                         (known.empty() ? std::string(" (this route takes none)")
                                        : " (allowed: " + join(known) + ")"));
        return record(m.route->pattern, req, res.status, start);
      }
      if (req.params.count(key) > 1) {
        answer_error(res, 400, "INVALID_PARAMETER_VALUE",
                     "query parameter " + shown(key) + " is given more than once");
        return record(m.route->pattern, req, res.status, start);
      }
    }
    dispatch(*m.route, m.captures, req, body, res);
    record(m.route->pattern, req, res.status, start);
    // Who did what: the token's id (never the token), the route and the answer, per write.
    if (req.method == "POST" || req.method == "DELETE")
      std::cerr << "activesense-api: token " << (tl_token_id.empty() ? "-" : tl_token_id) << ' '
                << req.method << ' ' << loggable(req.path) << " -> " << res.status << '\n';
  }

  static std::vector<std::string> allowed_params(RouteId id) {
    switch (id) {
      case RouteId::kExperiments:
        return {"state", "max_results", "page_token"};
      case RouteId::kBatches:
        return {"max_results", "page_token"};
      default:
        return {};
    }
  }

  void dispatch(const Route& route, const std::vector<std::string>& captures,
                const httplib::Request& req, const std::string& body, httplib::Response& res) {
    if (route.id == RouteId::kDashboard) return dashboard_file("index.html", req, res);
    if (route.id == RouteId::kDashboardFile) return dashboard_file(captures[0], req, res);
    std::string id;
    if (!captures.empty()) {
      id = captures[0];
      if (Status s = wire::ExperimentId::check(id, "experiment id"); !s)
        return answer_error(res, 400, "INVALID_PARAMETER_VALUE",
                            "experiment id " + shown(id) + " is not an id: " + s.error());
    }
    switch (route.id) {
      case RouteId::kExperiments:
        return req.method == "POST" ? submit(body, res) : list(req, res);
      case RouteId::kExperiment:
        return req.method == "DELETE" ? remove(id, res) : get(id, res);
      case RouteId::kStop:
        return stop(id, res);
      case RouteId::kBatches:
        return batches(id, req, res);
      case RouteId::kEvaluations:
        return evaluations(id, res);
      case RouteId::kPolicies:
        return policies(id, res);
      case RouteId::kPolicy:
        return policy(id, captures[1], req, res);
      case RouteId::kWarmStart:
        return warm_start(id, req, res);
      case RouteId::kWorkers:
        return answer_json(res, 200,
                           Json{{"workers", hooks.workers ? hooks.workers() : Json::array()}});
      case RouteId::kHealth:
        return health(res);
      case RouteId::kVersion:
        return answer_json(res, 200,
                           Json{{"service", "activesense-api"},
                                {"version", "0.1.0"},
                                {"api", "v1"},
                                {"schema_version", kSchemaVersion}});
      case RouteId::kMetrics:
        return metrics_text(res);
      case RouteId::kDashboard:
      case RouteId::kDashboardFile:
        return;  // served above
    }
  }

  // A dashboard file: revalidated on every load (no-cache + ETag), so an upgraded dashboard is
  // seen at once; the page may load only its own origin's scripts and styles and talk only to it.
  void dashboard_file(const std::string& name, const httplib::Request& req,
                      httplib::Response& res) {
    auto file = read_dashboard_file(options.dashboard, name);
    if (!file)
      return answer_error(
          res, 404, "RESOURCE_DOES_NOT_EXIST",
          file.error() +
              (options.dashboard.dir.empty() ? " (the API runs without --dashboard-dir)" : ""));
    const std::string etag = service::etag_of_sha256_hex(sha256_hex(file->bytes));
    res.set_header("ETag", etag);
    res.set_header("Cache-Control", "no-cache");
    res.set_header("X-Content-Type-Options", "nosniff");
    res.set_header("Referrer-Policy", "no-referrer");
    res.set_header("Content-Security-Policy",
                   "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' data:; "
                   "connect-src 'self'; base-uri 'none'; form-action 'none'; "
                   "frame-ancestors 'none'");
    if (req.has_header("If-None-Match") &&
        none_match(req.get_header_value("If-None-Match"), etag)) {
      res.status = 304;
      return;
    }
    res.status = 200;
    res.set_content(std::move(file->bytes), file->content_type);
  }

  // The experiment, or an answer already given (404 or 503).
  std::optional<ExperimentRow> find(const std::string& id, httplib::Response& res) {
    auto row = db.experiment(id);
    if (!row) {
      answer_error(res, row.error_value());
      return std::nullopt;
    }
    if (!row.value()) {
      answer_error(res, 404, "RESOURCE_DOES_NOT_EXIST", "no experiment " + shown(id));
      return std::nullopt;
    }
    return std::move(*row.value());
  }

  void submit(const std::string& text, httplib::Response& res) {
    auto body = parse_json_strictly(text, "the request body");
    if (!body) return answer_error(res, 400, "MALFORMED_REQUEST", body.error());
    auto s = parse_submission(body.value());
    if (!s) return answer_error(res, 400, "INVALID_PARAMETER_VALUE", s.error());
    std::string warm_start;
    if (s->warm_start_from) {
      const WarmStartFrom& w = *s->warm_start_from;
      auto source = db.experiment(w.experiment_id);
      if (!source) return answer_error(res, source.error_value());
      if (!source.value())
        return answer_error(
            res, 404, "RESOURCE_DOES_NOT_EXIST",
            "warm_start_from.experiment_id: no experiment " + shown(w.experiment_id));
      auto bytes = db.final_warm_start(w.experiment_id);
      if (!bytes) return answer_error(res, bytes.error_value());
      if (!bytes.value())
        return answer_error(res, 409, "INVALID_STATE",
                            "warm_start_from.experiment_id: experiment " + shown(w.experiment_id) +
                                " is " + std::string(wire::state_name(source.value()->state)) +
                                " and has no final A, b and weights to start from");
      if (w.policy_version) {
        auto latest = db.policy(w.experiment_id, std::nullopt);
        if (!latest) return answer_error(res, latest.error_value());
        const std::int64_t final_version = latest.value() ? latest.value()->version : 0;
        if (*w.policy_version != final_version)
          return answer_error(res, 400, "INVALID_PARAMETER_VALUE",
                              "warm_start_from.policy_version must be " +
                                  std::to_string(final_version) + ", the final version of " +
                                  shown(w.experiment_id) + " (only it carries A and b), got " +
                                  std::to_string(*w.policy_version));
      }
      warm_start = std::move(*bytes.value());
    }
    NewExperiment e;
    e.id = "exp-" + to_hex(random_bytes(6));
    e.submission_id = s->submission_id;
    e.fingerprint = s->fingerprint;
    e.name = s->name;
    e.config_json = s->config_json;
    e.warm_start_json = std::move(warm_start);
    e.batches_total = s->batches_total;
    e.max_attempts = s->max_attempts;
    auto done = db.submit(e);
    if (!done) return answer_error(res, done.error_value());
    const ExperimentRow& row = done->row;
    switch (done->outcome) {
      case SubmitOutcome::kCreated:
        res.set_header("Location", "/api/v1/experiments/" + row.id);
        answer_experiment(res, 201, row);
        if (hooks.changed) hooks.changed(row.id);
        return;
      case SubmitOutcome::kSameSubmission:
        res.set_header("Location", "/api/v1/experiments/" + row.id);
        return answer_experiment(res, 200, row);
      case SubmitOutcome::kConflict:
        return answer_error(res, 409, "RESOURCE_CONFLICT",
                            "submission_id " + shown(*s->submission_id) +
                                " was used for experiment " + row.id +
                                " with a different request; use a new submission_id");
    }
  }

  void list(const httplib::Request& req, httplib::Response& res) {
    std::optional<wire::ExperimentState> state;
    if (req.has_param("state")) {
      state = wire::parse_state(req.get_param_value("state"));
      if (!state)
        return answer_error(res, 400, "INVALID_PARAMETER_VALUE",
                            "state must be one of PENDING, RUNNING, SUCCEEDED, FAILED, STOPPED, "
                            "got " +
                                shown(req.get_param_value("state")));
    }
    std::int64_t limit = 100, after = 0;
    if (req.has_param("max_results")) {
      auto n = query_integer("max_results", req.get_param_value("max_results"), 1, 1000);
      if (!n) return answer_error(res, 400, "INVALID_PARAMETER_VALUE", n.error());
      limit = n.value();
    }
    const std::string scope =
        "experiments?state=" + (state ? std::string(wire::state_name(*state)) : "");
    if (req.has_param("page_token")) {
      auto t = read_page_token(db.token_secret(), scope, req.get_param_value("page_token"));
      if (!t) return answer_error(res, 400, "INVALID_PARAMETER_VALUE", t.error());
      after = t.value();
    }
    // One row more than asked for tells whether there is a next page.
    auto rows = db.experiments(state, after, static_cast<int>(limit) + 1);
    if (!rows) return answer_error(res, rows.error_value());
    const std::size_t n = std::min<std::size_t>(rows->size(), static_cast<std::size_t>(limit));
    std::string body = "{\"experiments\":[";
    for (std::size_t i = 0; i < n; ++i) {
      if (i > 0) body += ',';
      body += experiment_text((*rows)[i]);
    }
    body += ']';
    if (rows->size() > n)
      body += ",\"next_page_token\":" +
              dump(Json(make_page_token(db.token_secret(), scope, (*rows)[n - 1].seq)));
    body += '}';
    res.status = 200;
    res.set_content(body, "application/json");
  }

  void get(const std::string& id, httplib::Response& res) {
    if (auto row = find(id, res)) answer_experiment(res, 200, *row);
  }

  void stop(const std::string& id, httplib::Response& res) {
    auto r = db.stop(id);
    if (!r) return answer_error(res, r.error_value());
    if (r.value() == ChangeOutcome::kNotFound)
      return answer_error(res, 404, "RESOURCE_DOES_NOT_EXIST", "no experiment " + shown(id));
    auto row = find(id, res);
    if (!row) return;
    if (r.value() == ChangeOutcome::kWrongState)
      return answer_error(res, 409, "INVALID_STATE",
                          "experiment " + id + " is " + std::string(wire::state_name(row->state)) +
                              "; only PENDING or RUNNING experiments can be stopped");
    if (hooks.changed) hooks.changed(id);
    answer_experiment(res, 200, *row);
  }

  void remove(const std::string& id, httplib::Response& res) {
    auto before = find(id, res);
    if (!before) return;
    auto r = db.remove(id);
    if (!r) return answer_error(res, r.error_value());
    if (r.value() == ChangeOutcome::kNotFound)
      return answer_error(res, 404, "RESOURCE_DOES_NOT_EXIST", "no experiment " + shown(id));
    if (r.value() == ChangeOutcome::kWrongState)
      return answer_error(res, 409, "INVALID_STATE",
                          "experiment " + id + " is " +
                              std::string(wire::state_name(before->state)) +
                              "; only a finished experiment can be deleted (stop it first)");
    if (hooks.changed) hooks.changed(id);
    answer_json(res, 200, Json{{"id", id}, {"deleted", true}});
  }

  void batches(const std::string& id, const httplib::Request& req, httplib::Response& res) {
    if (!find(id, res)) return;
    std::int64_t limit = 100, after = -1;
    if (req.has_param("max_results")) {
      auto n = query_integer("max_results", req.get_param_value("max_results"), 1, 1000);
      if (!n) return answer_error(res, 400, "INVALID_PARAMETER_VALUE", n.error());
      limit = n.value();
    }
    const std::string scope = "batches/" + id;
    if (req.has_param("page_token")) {
      auto t = read_page_token(db.token_secret(), scope, req.get_param_value("page_token"));
      if (!t) return answer_error(res, 400, "INVALID_PARAMETER_VALUE", t.error());
      after = t.value();
    }
    auto rows = db.batches(id, after, static_cast<int>(limit) + 1);
    if (!rows) return answer_error(res, rows.error_value());
    Json out{{"batches", Json::array()}};
    const std::size_t n = std::min<std::size_t>(rows->size(), static_cast<std::size_t>(limit));
    for (std::size_t i = 0; i < n; ++i) {
      const BatchRow& b = (*rows)[i];
      Json report;
      try {
        report = Json::parse(b.report_json);
      } catch (const Json::exception&) {
        report = b.report_json;
      }
      out["batches"].push_back(
          {{"batch", b.batch}, {"report", report}, {"stored_at", b.stored_at}});
    }
    // Batch indices are ≥ 0; the token carries the last one shown.
    if (rows->size() > n)
      out["next_page_token"] = make_page_token(db.token_secret(), scope, (*rows)[n - 1].batch);
    answer_json(res, 200, out);
  }

  void evaluations(const std::string& id, httplib::Response& res) {
    if (!find(id, res)) return;
    auto e = db.evaluation(id);
    if (!e) return answer_error(res, e.error_value());
    Json out{{"evaluations", Json::array()}};
    if (e.value()) {
      try {
        out["evaluations"].push_back(Json::parse(*e.value()));
      } catch (const Json::exception&) {
        out["evaluations"].push_back(*e.value());
      }
    }
    answer_json(res, 200, out);
  }

  void policies(const std::string& id, httplib::Response& res) {
    if (!find(id, res)) return;
    auto list = db.policies(id);
    if (!list) return answer_error(res, list.error_value());
    Json out{{"policies", Json::array()}};
    for (const PolicyInfo& p : list.value())
      out["policies"].push_back({{"version", p.version},
                                 {"sha256", p.sha256},
                                 {"bytes", p.bytes},
                                 {"stored_at", p.stored_at}});
    answer_json(res, 200, out);
  }

  void policy(const std::string& id, const std::string& version_text, const httplib::Request& req,
              httplib::Response& res) {
    std::optional<std::int64_t> version;
    if (version_text != "latest") {
      auto v = query_integer("policy version", version_text, 0, std::int64_t{1} << 40);
      if (!v)
        return answer_error(res, 400, "INVALID_PARAMETER_VALUE", v.error() + " (or 'latest')");
      version = v.value();
    }
    if (!find(id, res)) return;
    auto p = db.policy(id, version);
    if (!p) return answer_error(res, p.error_value());
    if (!p.value())
      return answer_error(res, 404, "RESOURCE_DOES_NOT_EXIST",
                          version ? "experiment " + id + " has no policy version " +
                                        std::to_string(*version) + " (see its /policies)"
                                  : "experiment " + id + " has no policy yet");
    const std::string etag = service::etag_of_sha256_hex(p.value()->sha256);
    res.set_header("ETag", etag);
    res.set_header("X-Policy-Version", std::to_string(p.value()->version));
    res.set_header("Vary", "Accept-Encoding");
    // A numbered version never changes; latest moves during a run.
    res.set_header("Cache-Control", version ? "public, max-age=31536000, immutable" : "no-cache");
    if (req.has_header("If-None-Match") &&
        none_match(req.get_header_value("If-None-Match"), etag)) {
      res.status = 304;
      return;
    }
    res.status = 200;
    if (options.signing_key)
      res.set_header("X-Policy-Signature", signature_of(p.value()->sha256, p.value()->bytes));
    res.set_content(std::move(p.value()->bytes), "application/json");
  }

  // Ed25519 is deterministic: a policy's signature line is computed once per key and kept (robots
  // polling the latest policy ask for the same bytes again and again).
  std::string signature_of(const std::string& sha256_hex, const std::string& bytes) {
    {
      std::lock_guard lock(signatures_mutex);
      if (auto it = signatures.find(sha256_hex); it != signatures.end()) return it->second;
    }
    std::string line = options.signing_key->signature_line(bytes);
    std::lock_guard lock(signatures_mutex);
    if (signatures.size() >= 4096) signatures.clear();  // bounded: one run has some hundreds
    signatures.emplace(sha256_hex, line);
    return line;
  }

  void warm_start(const std::string& id, const httplib::Request& req, httplib::Response& res) {
    if (!find(id, res)) return;
    auto w = db.final_warm_start(id);
    if (!w) return answer_error(res, w.error_value());
    if (!w.value())
      return answer_error(res, 404, "RESOURCE_DOES_NOT_EXIST",
                          "experiment " + id +
                              " has no final warm start yet (it comes with the "
                              "last batch)");
    res.status = 200;
    res.set_header("Vary", "Accept-Encoding");
    if (req.get_header_value("Accept-Encoding").find("gzip") != std::string::npos) {
      res.set_header("Content-Encoding", "gzip");
      res.set_content(gzip(*w.value()), "application/octet-stream");
    } else {
      res.set_content(std::move(*w.value()), "application/octet-stream");
    }
  }

  void health(httplib::Response& res) {
    auto counts = db.count_by_state();
    if (!counts) return answer_error(res, counts.error_value());
    answer_json(res, 200, Json{{"status", "ok"}});
  }

  void metrics_text(httplib::Response& res) {
    std::vector<Gauge> gauges;
    auto counts = db.count_by_state();
    if (!counts) return answer_error(res, counts.error_value());
    Gauge g{"activesense_experiments", "Experiments in the database, by state.", {}};
    for (const auto& [state, n] : counts.value())
      g.samples.push_back({"state=\"" + label_value(state) + "\"", static_cast<double>(n)});
    gauges.push_back(std::move(g));
    if (hooks.gauges)
      for (auto& extra : hooks.gauges()) gauges.push_back(std::move(extra));
    res.status = 200;
    res.set_content(metrics.exposition(gauges), "text/plain; version=0.0.4; charset=utf-8");
  }
};

ApiServer::ApiServer(ServerOptions o, ResultsDb& db, Metrics& metrics, ServerHooks hooks)
    : impl_(std::make_unique<Impl>(std::move(o), db, metrics, std::move(hooks))) {}

ApiServer::~ApiServer() { stop(); }

Result<int> ApiServer::start() {
  Impl& s = *impl_;
  httplib::Server& http = s.http;
  if (!http.is_valid())
    return Result<int>::failure("the TLS certificate or key could not be loaded (--tls-cert " +
                                    s.options.tls_cert_path + ", --tls-key " +
                                    s.options.tls_key_path + ")",
                                ErrorKind::kInvalidArgument);
  const int threads = s.options.threads, max_queue = s.options.max_queue;
  http.new_task_queue = [threads, max_queue] { return new BoundedQueue(threads, max_queue); };
  http.set_tcp_nodelay(true);
  http.set_keep_alive_timeout(1);
  http.set_read_timeout(2, 0);
  http.set_write_timeout(5, 0);
  http.set_payload_max_length(s.options.max_body_bytes);
  http.set_pre_routing_handler(
      [&s](const httplib::Request& req, httplib::Response& res) { return s.pre_route(req, res); });
  const auto handler = [&s](const httplib::Request& req, httplib::Response& res) {
    s.handle(req, res, req.body, Clock::now());
  };
  // Routing is ours (segment matching in handle()); httplib only picks the method's list. Every
  // POST has a body to read (pre_route gives a bodiless one Content-Length 0).
  http.Get(".*", handler);
  http.Post(".*", [&s](const httplib::Request& req, httplib::Response& res,
                       const httplib::ContentReader& read) { s.handle_post(req, res, read); });
  http.Post(".*", handler);
  http.Delete(".*", handler);
  // Answers httplib makes itself (a 413 from the payload limit, a 400 for an unparsable request
  // line) get the JSON error body; handlers' own errors already have one.
  http.set_error_handler(httplib::Server::HandlerWithResponse(
      [max_body = s.options.max_body_bytes](const httplib::Request&, httplib::Response& res) {
        if (!res.body.empty()) return httplib::Server::HandlerResponse::Unhandled;
        const int st = res.status;
        const std::string code = st == 413   ? "REQUEST_LIMIT_EXCEEDED"
                                 : st == 404 ? "ENDPOINT_NOT_FOUND"
                                 : st < 500  ? "MALFORMED_REQUEST"
                                             : "INTERNAL_ERROR";
        answer_error(res, st, code,
                     st == 413 ? "the request body is over the API's limit of " +
                                     std::to_string(max_body) + " bytes"
                               : std::string("the request could not be served (HTTP ") +
                                     std::to_string(st) + ")");
        return httplib::Server::HandlerResponse::Handled;
      }));
  http.set_exception_handler(
      [](const httplib::Request&, httplib::Response& res, std::exception_ptr) {
        // The exception's text may carry internals; the answer never does.
        answer_error(res, 500, "INTERNAL_ERROR", "internal error; see the API's log");
      });
  // httplib 0.11.4 listens with a backlog of 5: a burst of connections (20 clients at once)
  // overflows it and waits out SYN retransmits. listen() again on the bound socket raises it.
  // httplib's default options set SO_REUSEPORT, with which a second API on the same port started
  // and took a share of the connections to an empty database: SO_REUSEADDR only (restarts still
  // bind at once), so a port in use is an error.
  http.set_socket_options([&s](socket_t sock) {
    int yes = 1;
    ::setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof(yes));
    s.listening_fd = sock;
  });
  int port = s.options.port;
  if (port == 0) {
    port = http.bind_to_any_port(s.options.host);
    if (port < 0)
      return Result<int>::failure("cannot listen on " + s.options.host + ":0",
                                  ErrorKind::kUnavailable);
  } else if (!http.bind_to_port(s.options.host, port)) {
    return Result<int>::failure(
        "cannot listen on " + s.options.host + ":" + std::to_string(port) + " (in use?)",
        ErrorKind::kUnavailable);
  }
  if (s.listening_fd >= 0) ::listen(s.listening_fd, SOMAXCONN);
  s.listener = std::thread([&s] {
    s.http.listen_after_bind();
    s.listen_returned = true;
  });
  return port;
}

void ApiServer::stop() {
  Impl& s = *impl_;
  if (!s.listener.joinable()) return;
  // listen_after_bind may not have set is_running yet; stop() is a no-op until it has.
  while (!s.http.is_running() && !s.listen_returned)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  s.http.stop();
  s.listener.join();
}

}  // namespace activesense::api
