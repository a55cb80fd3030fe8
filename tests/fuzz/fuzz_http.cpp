// libFuzzer target: whole HTTP requests against the API's server (cpp-httplib's parsing, the
// pre-routing checks, route matching, query strings, JSON bodies, every handler) over a loopback
// socket, as a client's bytes arrive: the handlers are reachable only through httplib's socket
// loop. One server per process on a fresh database (on /dev/shm when there is one: submissions
// fsync); each input is one connection, written, half-closed, and read to the end.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <string>

#include "metrics.hpp"
#include "results_db.hpp"
#include "server.hpp"

namespace {

int g_port = 0;

std::string fresh_dir() {
  const std::string base = std::filesystem::is_directory("/dev/shm") ? "/dev/shm" : "/tmp";
  std::string pattern = base + "/activesense-fuzz-http-XXXXXX";
  if (!::mkdtemp(pattern.data())) std::abort();
  return pattern;
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  using namespace activesense::api;
  static const std::string dir = fresh_dir();
  auto db = ResultsDb::open(dir + "/results.sqlite", 2);
  if (!db) {
    std::cerr << "fuzz_http: " << db.error() << '\n';
    std::abort();
  }
  // Alive until the process ends (libFuzzer exits without unwinding the fuzz loop).
  static auto* results = db.value().release();
  static auto* metrics = new Metrics();
  ServerOptions o;
  o.port = 0;
  o.threads = 2;
  o.max_body_bytes = std::size_t{64} << 10;  // the limit's paths without megabyte inputs
  static auto* server = new ApiServer(o, *results, *metrics, ServerHooks{});
  auto port = server->start();
  if (!port) {
    std::cerr << "fuzz_http: " << port.error() << '\n';
    std::abort();
  }
  g_port = port.value();
  std::atexit([] { std::filesystem::remove_all(dir); });
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(g_port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  // A refused connection is a finding (the server is gone); running short of local ports or of
  // the listen queue's room, after some hundred thousand connections in seconds, is the machine's
  // state, not the server's: such a connect is retried on a new socket, and reported with its errno
  // if it never succeeds. (A CI run once aborted here with no errno to tell which; the input
  // replayed alone passed.)
  int fd = -1;
  for (int attempt = 0;; ++attempt) {
    fd = ::socket(AF_INET, SOCK_STREAM, 0);
    if (fd < 0) std::abort();
    if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0) break;
    const int e = errno;
    ::close(fd);
    const bool transient = e == EADDRNOTAVAIL || e == EAGAIN || e == EINTR || e == ETIMEDOUT;
    if (!transient || attempt == 100) {
      std::cerr << "fuzz_http: connect to the server failed: " << std::strerror(e) << '\n';
      std::abort();
    }
    ::usleep(10000);
  }
  // The server answers every request within its read timeout; a hang is a finding.
  timeval tv{10, 0};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  std::size_t sent = 0;
  while (sent < size) {
    const ssize_t n = ::send(fd, data + sent, size - sent, MSG_NOSIGNAL);
    if (n <= 0) break;  // the server may close early (a refused body)
    sent += static_cast<std::size_t>(n);
  }
  ::shutdown(fd, SHUT_WR);
  char buffer[1 << 14];
  for (;;) {
    const ssize_t n = ::recv(fd, buffer, sizeof buffer, 0);
    if (n > 0) continue;
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
      std::cerr << "fuzz_http: no end of the answer within 10 s\n";
      std::abort();
    }
    break;
  }
  ::close(fd);
  // The server must still be serving.
  return 0;
}
