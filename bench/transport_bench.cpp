// The DDS transport alone for the learner's episode topic: one process publishes N real episodes,
// another takes them as the learner does (waitset, take) and drops them, so the figure can be put
// beside ddsperf's for the same message size and beside bench_ingest's (which adds the store).
// Both print their threads' CPU time per message.
//   bench_transport sub DOMAIN N      prints the rate from the first to the N-th sample
//   bench_transport pub DOMAIN N
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>

#include "dds/dds.hpp"
#include "dds/messages.hpp"
#include "episode/batch.hpp"

using namespace activesense;
using Clock = std::chrono::steady_clock;

// CPU seconds per thread of this process so far (name -> user+sys), from /proc.
static void print_thread_cpu(const char* who, long messages) {
  namespace fs = std::filesystem;
  for (const auto& t : fs::directory_iterator("/proc/self/task")) {
    std::ifstream in(t.path() / "stat");
    std::string line;
    std::getline(in, line);
    const auto open = line.find('('), close = line.rfind(')');
    std::istringstream rest(line.substr(close + 2));
    std::string f;
    long ut = 0, st = 0;
    for (int i = 3; i <= 15 && rest >> f; ++i) {
      if (i == 14) ut = std::stol(f);
      if (i == 15) st = std::stol(f);
    }
    if (ut + st > 0)
      std::fprintf(stderr, "  %s thread %s: %.3f s cpu, %.2f us per message\n", who,
                   line.substr(open + 1, close - open - 1).c_str(), (ut + st) / 100.0,
                   (ut + st) * 1e4 / messages);
  }
}

int main(int argc, char** argv) {
  if (argc != 4 || (std::string(argv[1]) != "pub" && std::string(argv[1]) != "sub")) {
    std::fprintf(stderr, "usage: bench_transport pub|sub DOMAIN N\n");
    return 2;
  }
  dds::DomainOptions o;
  o.domain_id = static_cast<std::uint32_t>(std::stoul(argv[2]));
  const long n = std::stol(argv[3]);
  auto p = dds::Participant::create(o);
  if (!p) return std::fprintf(stderr, "%s\n", p.error().c_str()), 1;
  if (std::string(argv[1]) == "sub") {
    auto r = dds::open_reader<activesense_msg_EpisodeResult>(*p.value());
    if (!r) return std::fprintf(stderr, "%s\n", r.error().c_str()), 1;
    auto ws = dds::WaitSet::create(*p.value());
    if (!ws || !ws->attach(r->get())) return 1;
    long got = 0, transitions = 0;
    Clock::time_point t0;
    while (got < n) {
      ws->wait(0.1);
      r->take(
          [&](const activesense_msg_EpisodeResult& m) {
            if (got++ == 0) t0 = Clock::now();
            transitions += m.actions._length;
          },
          256);
    }
    const double s = std::chrono::duration<double>(Clock::now() - t0).count();
    print_thread_cpu("sub", n);
    std::printf(
        "transport: %ld episodes, %ld transitions in %.3f s: %.0f episodes/s, %.0f transitions/s\n",
        got, transitions, s, (got - 1) / s, transitions / s);
    return 0;
  }
  EpisodeConfig cfg;
  auto policy = make_always_policy(SensingAction::kLookAtBall);
  const auto pool = run_episodes(cfg, *policy, 99, 0, 40, 2);
  std::vector<dds::EpisodeMessage> messages(pool.size());
  for (std::size_t i = 0; i < pool.size(); ++i)
    dds::encode_episode("transport", i, "bench", 0, pool[i], messages[i]);
  auto w = dds::open_writer<activesense_msg_EpisodeResult>(*p.value());
  if (!w) return std::fprintf(stderr, "%s\n", w.error().c_str()), 1;
  while (w->matched_readers() == 0) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const auto t0 = Clock::now();
  for (long i = 0; i < n; ++i) {
    if (!w->write(messages[i % messages.size()].msg)) return 1;
  }
  w->flush();
  print_thread_cpu("pub", n);
  const double s = std::chrono::duration<double>(Clock::now() - t0).count();
  std::printf("publisher: %ld episodes in %.3f s: %.0f episodes/s\n", n, s, n / s);
  std::this_thread::sleep_for(std::chrono::seconds(1));
  return 0;
}
