// The peer scripts/bench_api measures activesense-api against: a bare cpp-httplib server that
// answers GET PATH with bytes read once into memory, on the API's server settings (a pool of
// --threads, TCP_NODELAY, 1 s keep-alive, the same read and write timeouts and listen backlog)
// and nothing else (no routing of its own, no database, no metrics), so the ratio is what the API
// adds.
#include <httplib.h>
#include <signal.h>
#include <sys/socket.h>

#include <atomic>
#include <chrono>
#include <fstream>
#include <iostream>
#include <iterator>
#include <map>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "flags.hpp"

namespace {

constexpr const char* kHelp = R"(usage: bench_api_peer_server [FLAGS] PATH=FILE...

Serves each FILE's bytes (read once at start) at GET PATH, as application/json, on 127.0.0.1 and
any free port, printed as "listening on http://127.0.0.1:PORT". Ends on SIGTERM or SIGINT.

  --threads N        requests served at once (default 8, as activesense-api)
  --port-file FILE   also write the bound port to FILE
  --help             this text
)";

struct Route {
  std::string path;
  std::string body;
};

// httplib matches a route as a regular expression: the path's metacharacters are escaped.
std::string regex_literal(const std::string& path) {
  std::string out;
  for (char c : path) {
    if (std::string_view(R"(\^$.|?*+()[]{})").find(c) != std::string_view::npos) out += '\\';
    out += c;
  }
  return out;
}

int fail(const std::string& message) {
  std::cerr << "bench_api_peer_server: " << message << '\n';
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace activesense;
  std::vector<std::string> flag_args;
  std::vector<Route> routes;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a.rfind("--", 0) == 0) {
      flag_args.push_back(a);
      if (a.find('=') == std::string::npos && a != "--help" && i + 1 < argc)
        flag_args.push_back(argv[++i]);
      continue;
    }
    const auto eq = a.find('=');
    if (eq == std::string::npos || eq == 0 || a[0] != '/')
      return fail("expected PATH=FILE with PATH starting with '/', got '" + a + "'");
    std::ifstream in(a.substr(eq + 1), std::ios::binary);
    if (!in) return fail("cannot read " + a.substr(eq + 1));
    routes.push_back({a.substr(0, eq), std::string(std::istreambuf_iterator<char>(in), {})});
  }
  auto flags = cli::parse_flags(flag_args, {"threads", "port-file"}, {"help"});
  if (!flags) return fail(flags.error());
  if (flags->has("help")) {
    std::cout << kHelp;
    return 0;
  }
  int threads = 8;
  if (Status s = cli::read_number<int>(flags.value(), "threads", threads, 1, 1024); !s)
    return fail(s.error());
  if (routes.empty()) return fail("no PATH=FILE to serve (see --help)");

  // Signals are taken by sigwait below, never by a handler: blocked before any thread starts.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGTERM);
  sigaddset(&stop_signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);
  signal(SIGPIPE, SIG_IGN);

  httplib::Server http;
  http.new_task_queue = [threads] { return new httplib::ThreadPool(threads); };
  http.set_tcp_nodelay(true);
  http.set_keep_alive_timeout(1);
  http.set_read_timeout(2, 0);
  http.set_write_timeout(5, 0);
  for (const Route& r : routes) {
    const std::string* body = &r.body;
    http.Get(regex_literal(r.path), [body](const httplib::Request&, httplib::Response& res) {
      res.set_content(*body, "application/json");
    });
  }
  // As activesense-api: listen() again on the bound socket for a backlog of SOMAXCONN rather than
  // httplib's 5, so that wrk's reconnects never wait out SYN retransmits on one side only.
  int listening_fd = -1;
  http.set_socket_options([&listening_fd](socket_t sock) {
    httplib::default_socket_options(sock);
    listening_fd = sock;
  });
  const int port = http.bind_to_any_port("127.0.0.1");
  if (listening_fd >= 0) ::listen(listening_fd, SOMAXCONN);
  if (port < 0) {
    std::cerr << "bench_api_peer_server: cannot listen on 127.0.0.1:0\n";
    return 1;
  }
  std::cout << "listening on http://127.0.0.1:" << port << std::endl;
  if (auto f = flags->get("port-file")) std::ofstream(*f) << port << '\n';
  std::atomic<bool> listen_returned{false};
  std::thread listener([&] {
    http.listen_after_bind();
    listen_returned = true;
  });
  int signal_number = 0;
  sigwait(&stop_signals, &signal_number);
  // stop() is a no-op until listen_after_bind has set is_running.
  while (!http.is_running() && !listen_returned)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  http.stop();
  listener.join();
  return 0;
}
