// LSTDQ speed on tests/data/lstdq-synthetic (200,000 samples, 324 features): one solve on one
// thread and on all cores (best of 5), checked against the reference answer; and the time of one
// LSPI iteration at 1,000,000 samples (the set repeated five times). Beside them, the floor: only
// the scattered adds an LSTDQ solve cannot avoid (ΦᵀΦ's upper triangle and Φᵀ Φ′, one product
// added per pair of nonzeros, with φ(s′, π(s′)) made beforehand), into one zeroed matrix.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <string>
#include <thread>
#include <vector>

#include "support/lstdq_synthetic.hpp"

using namespace activesense;

// Best of n: wall-clock seconds, and (into cpu_s) the process's CPU seconds of the same run,
// which a loaded machine inflates less (time spent descheduled is not counted).
template <class F>
double best_of(int n, F&& f, double* cpu_s = nullptr) {
  double best = 1e30, best_cpu = 1e30;
  for (int i = 0; i < n; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    timespec c0{}, c1{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &c0);
    f();
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &c1);
    best = std::min(best,
                    std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    best_cpu =
        std::min(best_cpu, double(c1.tv_sec - c0.tv_sec) + 1e-9 * double(c1.tv_nsec - c0.tv_nsec));
  }
  if (cpu_s != nullptr) *cpu_s = best_cpu;
  return best;
}

// FNV-1a of the weights' bytes: equal fingerprints, equal bits (compares builds in one line).
std::uint64_t fingerprint(const Eigen::VectorXd& w) {
  std::uint64_t h = 1469598103934665603ULL;
  const auto* b = reinterpret_cast<const unsigned char*>(w.data());
  for (std::size_t i = 0; i < sizeof(double) * static_cast<std::size_t>(w.size()); ++i)
    h = (h ^ b[i]) * 1099511628211ULL;
  return h;
}

// The timed part of the floor, a function of its own so that `valgrind --tool=callgrind` counts
// its instructions apart from the set-up. `order`: the samples in the order to add them (all of
// them, each once).
[[gnu::noinline]] void scatter_adds(const lspi::Problem& p, const std::vector<std::int32_t>& order,
                                    bool prefetch,
                                    const std::vector<std::int64_t>& next_offset,
                                    const std::vector<int>& next_index,
                                    const std::vector<double>& next_value, std::vector<double>& M) {
  const int k = p.feature_count;
  std::fill(M.begin(), M.end(), 0.0);
  for (std::size_t i = 0; i < order.size(); ++i) {
    const auto s = static_cast<std::size_t>(order[i]);
    // Taken out of sample order, the samples' arrays are no longer read in a stream the
    // hardware prefetches: their lines are asked for eight samples ahead.
    if (prefetch && i + 8 < order.size()) {
      const auto f = static_cast<std::size_t>(order[i + 8]);
      for (const std::int64_t at : {p.phi_offset[f], p.phi_offset[f + 1] - 1}) {
        __builtin_prefetch(p.phi_index.data() + at);
        __builtin_prefetch(p.phi_value.data() + at);
      }
      __builtin_prefetch(p.phi_value.data() + p.phi_offset[f] + 8);
      for (const std::int64_t at : {next_offset[f], next_offset[f + 1] - 1}) {
        __builtin_prefetch(next_index.data() + at);
        __builtin_prefetch(next_value.data() + at);
      }
      __builtin_prefetch(next_value.data() + next_offset[f] + 8);
    }
    const std::int64_t e0 = p.phi_offset[s], e1 = p.phi_offset[s + 1];
    const std::int64_t f0 = next_offset[s], f1 = next_offset[s + 1];
    for (std::int64_t e = e0; e < e1; ++e) {
      const double u = p.phi_value[e];
      double* row = M.data() + static_cast<std::size_t>(p.phi_index[e]) * k;
      for (std::int64_t q = e; q < e1; ++q) row[p.phi_index[q]] += u * p.phi_value[q];
      for (std::int64_t q = f0; q < f1; ++q) row[next_index[q]] -= u * next_value[q];
    }
  }
}

// The floor of one solve's accumulation on one thread: the products of every sample's pairs of
// nonzeros added into a k × k matrix, with nothing else (no next-state look-up, no greedy action,
// no solve). The next-state rows are made beforehand and not timed.
// grouped: the samples taken action block by action block (each block in sample order, with
// their arrays prefetched), so that a run of samples adds into a 36-row slab of the matrix only
// (tried in the solver on 24 December and not kept: docs/speed-2026-12-24-lstdq.md);
// otherwise in sample order.
double scatter_floor(const lspi::Problem& p, const Eigen::VectorXd& w, int repeats, bool grouped,
                     double& checksum, double& cpu_s) {
  const std::size_t n = p.size();
  const int k = p.feature_count;
  std::vector<std::int64_t> next_offset{0};
  std::vector<int> next_index;
  std::vector<double> next_value;
  std::vector<int> idx(static_cast<std::size_t>(p.max_next_nonzeros));
  std::vector<double> val(idx.size());
  for (std::size_t s = 0; s < n; ++s) {
    int best = 0;
    double best_q = -INFINITY;
    for (int a = 0; a < p.action_count; ++a) {
      const int c = p.next_features(p.next_state[s], a, idx.data(), val.data());
      double q = 0;
      for (int i = 0; i < c; ++i) q += w[idx[i]] * val[i];
      if (q > best_q) best_q = q, best = a;
    }
    const int c =
        p.absorbing[s] ? 0 : p.next_features(p.next_state[s], best, idx.data(), val.data());
    next_index.insert(next_index.end(), idx.begin(), idx.begin() + c);
    next_value.insert(next_value.end(), val.begin(), val.begin() + c);
    next_offset.push_back(static_cast<std::int64_t>(next_index.size()));
  }
  std::vector<std::int32_t> order;
  const int block = k / p.action_count;
  for (int a = 0; a < (grouped ? p.action_count : 1); ++a)
    for (std::size_t s = 0; s < n; ++s)
      if (!grouped || (p.phi_offset[s] < p.phi_offset[s + 1] &&
                       p.phi_index[static_cast<std::size_t>(p.phi_offset[s])] / block == a))
        order.push_back(static_cast<std::int32_t>(s));
  if (order.size() != n) {
    std::fprintf(stderr, "bench_lstdq: samples are not in one action block each\n");
    std::exit(1);
  }
  std::vector<double> M(static_cast<std::size_t>(k) * k);
  return best_of(
      repeats,
      [&] {
        scatter_adds(p, order, grouped, next_offset, next_index, next_value, M);
        checksum = 0;
        for (double x : M) checksum += x;
      },
      &cpu_s);
}

int main(int argc, char** argv) {
  std::string dir = std::string(ACTIVESENSE_TEST_DATA_DIR) + "/lstdq-synthetic";
  // --repeats N: best of N (default 5) for the 200,000-sample figures; --solve-only: skip the
  // 1,000,000-sample LSPI iteration (for many quick interleaved rounds on a noisy machine).
  int repeats = 5;
  bool solve_only = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help") {
      std::printf("usage: bench_lstdq [DATA_DIR] [--repeats N] [--solve-only]\n");
      return 0;
    }
    if (a == "--solve-only") {
      solve_only = true;
    } else if (a == "--repeats" && i + 1 < argc) {
      repeats = std::atoi(argv[++i]);
      if (repeats < 1 || repeats > 1000) {
        std::fprintf(stderr, "bench_lstdq: --repeats wants 1 to 1000\n");
        return 2;
      }
    } else if (!a.empty() && a[0] != '-') {
      dir = a;
    } else {
      std::fprintf(stderr, "bench_lstdq: unknown argument '%s' (see --help)\n", a.c_str());
      return 2;
    }
  }
  auto data = testing_support::load_synthetic_lstdq(dir);
  if (!data) {
    std::fprintf(stderr, "bench_lstdq: %s\n", data.error().c_str());
    return 1;
  }
  for (const bool grouped : {false, true}) {
    double checksum = 0, floor_cpu_s = 0;
    const double floor_s = scatter_floor(data->problem, data->policy_weights, repeats, grouped,
                                         checksum, floor_cpu_s);
    std::printf(
        "floor%s: the scattered adds alone, 200000 samples, 1 thread: %.4f s, CPU %.4f s "
        "(checksum %.3e)\n",
        grouped ? " by action block" : "", floor_s, floor_cpu_s, checksum);
  }
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  for (int threads : {1, cores}) {
    lspi::Options o;
    o.threads = threads;
    double rel = 0;
    std::uint64_t bits = 0;
    std::string failed;
    double cpu_s = 0;
    const double t = best_of(
        repeats,
        [&] {
          auto s = lspi::lstdq(data->problem, data->policy_weights, o);
          if (!s) {
            failed = s.error();
            return;
          }
          rel = (s->weights - data->reference_weights).norm() / data->reference_weights.norm();
          bits = fingerprint(s->weights);
        },
        &cpu_s);
    if (!failed.empty()) {
      std::fprintf(stderr, "bench_lstdq: %s\n", failed.c_str());
      return 1;
    }
    std::printf(
        "lstdq 200000 samples, %d thread(s): %.4f s, CPU %.4f s (relative error %.1e, weights "
        "%016llx)\n",
        threads, t, cpu_s, rel, static_cast<unsigned long long>(bits));
    if (threads == cores) break;
  }
  if (solve_only) return 0;
  // 1,000,000 samples: the same samples five times over.
  lspi::Problem big = data->problem;
  for (int rep = 1; rep < 5; ++rep)
    for (std::size_t s = 0; s < data->problem.size(); ++s) {
      const auto b = data->problem.phi_offset[s], e = data->problem.phi_offset[s + 1];
      big.add(&data->problem.phi_index[b], &data->problem.phi_value[b], static_cast<int>(e - b),
              data->problem.reward[s], data->problem.absorbing[s], data->problem.next_state[s]);
    }
  for (int threads : {1, cores}) {
    lspi::Options o;
    o.threads = threads;
    o.max_iterations = 1;
    const double t = best_of(3, [&] { (void)lspi::lspi(big, data->policy_weights, o); });
    std::printf("lspi iteration (incl. the fixed part) 1000000 samples, %d thread(s): %.4f s\n",
                threads, t);
    if (threads == cores) break;
  }
  return 0;
}
