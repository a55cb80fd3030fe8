// The HTTP side of activesense-api (cpp-httplib 0.11.4): the /api/v1 routes over the results
// database, the dashboard's static files (GET /, /dashboard/FILE), errors in MLflow's vocabulary,
// and what Debian's cpp-httplib does not do by itself: 405 with Allow (routes are matched here,
// segment by segment, before httplib routes), refusing chunked or encoded request bodies before
// they are read, a JSON 500 without the exception's text, a bounded request queue (503 +
// Retry-After beyond it), TCP_NODELAY and a 1 s keep-alive so that stop() returns within about a
// second even with idle clients; bearer tokens with scopes and a per-token request rate checked
// before routing (401 + WWW-Authenticate, 403, 429 + Retry-After), and a log line per write
// naming the token's id. Thread safety: handlers run on the pool's threads; start/stop from
// one controlling thread.
#pragma once

#include <httplib.h>

#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

#include "dashboard_files.hpp"
#include "metrics.hpp"
#include "policy/policy_signature.hpp"
#include "results_db.hpp"
#include "status/result.hpp"

namespace activesense::api {

struct ServerOptions {
  std::string host = "127.0.0.1";
  int port = 8080;  // 0: any free port
  int threads = 8;
  int max_queue = 64;  // connections waiting for a thread beyond `threads`
  std::size_t max_body_bytes = std::size_t{1} << 20;
  // All header fields together (names, values, 4 bytes each for ": " and CRLF). Debian's httplib
  // refuses one line over 8 KiB (400) but takes any number of lines (10 MB of headers answered 200,
  // measured): beyond this the answer is 431. It bounds what a request may carry, not what is read
  // (the read timeout does that).
  std::size_t max_header_bytes = 64 * 1024;
  DashboardFiles dashboard;  // GET / and /dashboard/FILE
  // Bearer tokens (access_tokens.hpp): the HMAC key their secrets are stored under. Every route
  // but /healthz, /version, the dashboard's files and (unless metrics_need_token) /metrics needs
  // a token: read scope for GET and HEAD, write scope for POST and DELETE.
  std::string token_key;
  bool metrics_need_token = false;
  // Requests per second each token may make (a token bucket of `token_burst`); 0: no limit.
  double token_rate_per_s = 0;
  double token_burst = 20;
  // Signs every policy file served (X-Policy-Signature: the FILE.sig line of its exact bytes,
  // policy_signature.hpp). Without one the policy routes answer no signature (tests only: the
  // process always has one).
  std::optional<PolicySigningKey> signing_key;
  // HTTPS (httplib::SSLServer, OpenSSL) when both are set: the certificate chain and its private
  // key, PEM files (checked by check_tls_files first).
  std::string tls_cert_path, tls_key_path;
};

// The certificate and key files an HTTPS server would use: readable PEM, a certificate chain and
// a private key that belong together, the server's certificate not expired. The message names the
// file and what is wrong. A certificate not valid yet passes with a warning (server.cpp says why).
struct TlsFilesCheck {
  std::string warning;  // "" when there is nothing to warn of
};
Result<TlsFilesCheck> check_tls_files(const std::string& cert_path, const std::string& key_path);

// What the HTTP side asks of the rest of the process.
struct ServerHooks {
  // GET /workers: the processes seen and whether they are live.
  std::function<nlohmann::json()> workers;
  // Extra gauges for /metrics (live processes by role).
  std::function<std::vector<Gauge>()> gauges;
  // An experiment's wanted state changed (stopped, submitted): the bridge republishes.
  std::function<void(const std::string& id)> changed;
};

class ApiServer {
 public:
  ApiServer(ServerOptions o, ResultsDb& db, Metrics& metrics, ServerHooks hooks);
  ~ApiServer();
  ApiServer(const ApiServer&) = delete;
  ApiServer& operator=(const ApiServer&) = delete;
  // Binds and starts serving on a thread of its own; the bound port.
  Result<int> start();
  // Stops accepting, lets requests in progress end (idle keep-alive clients within ~1 s), joins.
  void stop();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace activesense::api
