// Simulation speed: frames per second per core with the configured particle count, episodes per
// second and the real-time factor (simulated seconds per wall second), on 1 thread and on all; with
// --opponent the opponent plays (and the filter runs its kicked mode). Also a fingerprint of every
// episode's outcome, return, rewards, actions and augmented states (the filter's estimates and
// entropies), to show that a faster build gives the same episodes bit for bit, and the heap
// allocations per simulated frame (counted by this binary's operator new).
#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <new>
#include <string>
#include <thread>
#include <vector>

#include "config/experiment_config.hpp"
#include "episode/batch.hpp"

namespace {

// Every heap allocation of the process, to report allocations per frame (a bench-only counter).
std::atomic<long> allocations{0};

}  // namespace

void* operator new(std::size_t n) {
  allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

using namespace activesense;

namespace {

// CPU seconds of the whole process (all threads): less disturbed than the wall clock by other
// processes on shared cores.
double process_cpu_s() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

// FNV-1a over the bytes of each value: any changed bit of any episode changes the fingerprint.
struct Fingerprint {
  std::uint64_t h = 14695981039346656037ULL;
  void bytes(const void* p, std::size_t n) {
    const auto* b = static_cast<const unsigned char*>(p);
    for (std::size_t i = 0; i < n; ++i) h = (h ^ b[i]) * 1099511628211ULL;
  }
  void add(double v) { bytes(&v, sizeof v); }
  void add(std::uint64_t v) { bytes(&v, sizeof v); }
};

std::uint64_t fingerprint(const std::vector<EpisodeResult>& results) {
  Fingerprint f;
  for (const EpisodeResult& r : results) {
    f.add(r.seed);
    f.add(static_cast<std::uint64_t>(r.outcome));
    f.add(r.miss_distance_cm);
    f.add(r.total_return);
    f.add(r.duration_s);
    for (double x : r.rewards) f.add(x);
    for (SensingAction a : r.actions) f.add(static_cast<std::uint64_t>(a));
    for (const AugmentedState& s : r.states) {
      for (double x : {s.ball_distance_cm, s.ball_bearing_rad, s.goal_bearing_rad, s.robot_entropy,
                       s.ball_entropy, s.goal_bearing_entropy, s.pan_rad, s.ball_speed_cm_s,
                       s.opponent_distance_cm, s.opponent_free_distance_cm})
        f.add(x);
      for (double x : s.target_pan_rad) f.add(x);
      f.add(static_cast<std::uint64_t>(s.ball_held));
    }
  }
  return f.h;
}

void usage(std::FILE* to) {
  std::fprintf(to,
               "usage: bench_episode [--episodes N] [--particles P] [--opponent]\n"
               "                     [--policies ball,pointing,random,greedy] [--threads T]\n"
               "  Prints, per policy and thread count: episodes/s, frames/s per core, the\n"
               "  real-time factor per core, in total and per CPU second (all threads), heap\n"
               "  allocations per frame, and the fingerprint of all episodes (equal across builds\n"
               "  and thread counts when the episodes are bit-identical). Defaults: 400 episodes,\n"
               "  200 particles, no opponent, ball,pointing,random, 1 thread and then all cores\n"
               "  (--threads T: T only).\n");
}

// A whole number in [lo, hi], or nothing.
bool parse_int(const char* s, int lo, int hi, int& out) {
  char* end = nullptr;
  errno = 0;
  const long v = std::strtol(s, &end, 10);
  if (end == s || *end != '\0' || errno != 0 || v < lo || v > hi) return false;
  out = static_cast<int>(v);
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  int episodes = 400, particles = 200, only_threads = 0;
  bool opponent = false;
  std::vector<std::string> policies = {"ball", "pointing", "random"};
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const bool has_value = i + 1 < argc;
    if (a == "--help") {
      usage(stdout);
      return 0;
    }
    if (a == "--opponent") {
      opponent = true;
    } else if (a == "--episodes" && has_value) {
      if (!parse_int(argv[++i], 1, 10000000, episodes)) {
        std::fprintf(stderr, "bench_episode: --episodes wants 1..10000000, not '%s'\n", argv[i]);
        return 2;
      }
    } else if (a == "--particles" && has_value) {
      if (!parse_int(argv[++i], 1, 100000, particles)) {
        std::fprintf(stderr, "bench_episode: --particles wants 1..100000, not '%s'\n", argv[i]);
        return 2;
      }
    } else if (a == "--threads" && has_value) {
      if (!parse_int(argv[++i], 1, 1024, only_threads)) {
        std::fprintf(stderr, "bench_episode: --threads wants 1..1024, not '%s'\n", argv[i]);
        return 2;
      }
    } else if (a == "--policies" && has_value) {
      policies.clear();
      std::string list = argv[++i];
      for (std::size_t at = 0; at <= list.size();) {
        const std::size_t comma = std::min(list.find(',', at), list.size());
        const std::string name = list.substr(at, comma - at);
        if (name != "ball" && name != "pointing" && name != "random" && name != "greedy") {
          std::fprintf(stderr,
                       "bench_episode: unknown policy '%s' (ball, pointing, random, greedy)\n",
                       name.c_str());
          return 2;
        }
        policies.push_back(name);
        at = comma + 1;
      }
    } else {
      std::fprintf(stderr, "bench_episode: unknown or incomplete argument %s (try --help)\n",
                   a.c_str());
      return 2;
    }
  }
  ExperimentConfig c;
  c.episode.filter.particle_count = particles;
  c.episode.opponent = opponent;
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  std::vector<int> thread_counts = only_threads ? std::vector<int>{only_threads}
                                   : cores > 1  ? std::vector<int>{1, cores}
                                                : std::vector<int>{1};
  std::printf("episode benchmark: %d episodes per row, %d particles, %s\n", episodes, particles,
              opponent ? "with the opponent" : "no opponent");
  std::printf("%-10s %8s %12s %14s %10s %10s %10s %12s %18s\n", "policy", "threads", "episodes/s",
              "frames/s/core", "RTF/core", "RTF total", "RTF/CPU-s", "allocs/frame", "fingerprint");
  for (const std::string& name : policies) {
    std::unique_ptr<SensingPolicy> p = name == "ball"
                                           ? make_always_policy(SensingAction::kLookAtBall)
                                       : name == "pointing" ? make_pointing_policy(c.pointing)
                                       : name == "greedy"   ? make_greedy_entropy_policy(c.greedy)
                                                            : make_random_policy();
    for (int threads : thread_counts) {
      const long allocs0 = allocations.load();
      const double cpu0 = process_cpu_s();
      const auto t0 = std::chrono::steady_clock::now();
      auto run = run_episodes(c.episode, *p, 77, 0, episodes, threads);
      const double wall =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const double cpu = process_cpu_s() - cpu0;
      if (!run) {
        std::fprintf(stderr, "bench_episode: %s\n", run.error().c_str());
        return 1;
      }
      const auto& results = run.value();
      const long allocs = allocations.load() - allocs0;
      double sim_s = 0;
      for (const auto& r : results) sim_s += r.duration_s;
      const double frames = sim_s * c.episode.world.frame_rate_hz;
      std::printf("%-10s %8d %12.1f %14.0f %10.0f %10.0f %10.0f %12.2f %18.16llx\n", name.c_str(),
                  threads, episodes / wall, frames / wall / threads, sim_s / wall / threads,
                  sim_s / wall, sim_s / cpu, allocs / frames,
                  static_cast<unsigned long long>(fingerprint(results)));
    }
  }
  return 0;
}
