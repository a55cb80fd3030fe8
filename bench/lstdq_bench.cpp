// LSTDQ speed on tests/data/lstdq-synthetic (200,000 samples, 324 features): one solve on one
// thread and on all cores (best of 5), checked against the reference answer; and the time of one
// LSPI iteration at 1,000,000 samples (the set repeated five times). Beside them, the floor: only
// the scattered adds an LSTDQ solve cannot avoid (ΦᵀΦ's upper triangle and Φᵀ Φ′, one product
// added per pair of nonzeros, with φ(s′, π(s′)) made beforehand), into one zeroed matrix, in
// sample order and in three orders that keep a run of samples in a few rows of the matrix.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <string>
#include <thread>
#include <utility>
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
std::uint64_t fingerprint(const double* x, std::size_t count) {
  std::uint64_t h = 1469598103934665603ULL;
  const auto* b = reinterpret_cast<const unsigned char*>(x);
  for (std::size_t i = 0; i < sizeof(double) * count; ++i) h = (h ^ b[i]) * 1099511628211ULL;
  return h;
}

// The samples' nonzeros and their next-state rows φ(s′, π(s′)), flat, in the order the floor
// adds them.
struct FloorSamples {
  std::vector<std::int64_t> offset{0}, next_offset{0};
  std::vector<int> index, next_index;
  std::vector<double> value, next_value;
};

// The timed part of the floor, a function of its own so that `valgrind --tool=callgrind` counts
// its instructions apart from the set-up. `order`: the samples in the order to add them (all of
// them, each once) when kOrdered, else sample order; with kPrefetch, the lines of the sample eight
// ahead are asked for first (taken out of order, the arrays are no longer a stream the hardware
// prefetches).
template <bool kOrdered, bool kPrefetch>
[[gnu::noinline]] void scatter_adds(const FloorSamples& f, int k,
                                    const std::vector<std::int32_t>& order,
                                    std::vector<double>& M) {
  std::fill(M.begin(), M.end(), 0.0);
  const std::size_t n = f.offset.size() - 1;
  for (std::size_t i = 0; i < n; ++i) {
    // Sample order without an order array: the plain loop (the indirection cost ~5 %).
    const std::size_t s = kOrdered ? static_cast<std::size_t>(order[i]) : i;
    if (kPrefetch && i + 8 < n) {
      const auto t = static_cast<std::size_t>(order[i + 8]);
      for (const std::int64_t at : {f.offset[t], f.offset[t + 1] - 1}) {
        __builtin_prefetch(f.index.data() + at);
        __builtin_prefetch(f.value.data() + at);
      }
      __builtin_prefetch(f.value.data() + f.offset[t] + 8);
      for (const std::int64_t at : {f.next_offset[t], f.next_offset[t + 1] - 1}) {
        __builtin_prefetch(f.next_index.data() + at);
        __builtin_prefetch(f.next_value.data() + at);
      }
      __builtin_prefetch(f.next_value.data() + f.next_offset[t] + 8);
    }
    const std::int64_t e0 = f.offset[s], e1 = f.offset[s + 1];
    const std::int64_t n0 = f.next_offset[s], n1 = f.next_offset[s + 1];
    for (std::int64_t e = e0; e < e1; ++e) {
      const double u = f.value[e];
      double* row = M.data() + static_cast<std::size_t>(f.index[e]) * k;
      for (std::int64_t q = e; q < e1; ++q) row[f.index[q]] += u * f.value[q];
      for (std::int64_t q = n0; q < n1; ++q) row[f.next_index[q]] -= u * f.next_value[q];
    }
  }
}

// The orders the floor is measured in. By action block: a run of samples adds into one 36-row
// slab of the matrix (93 kB) only; by block pair (a, π(s′)): into one 36 × 36 block of ΦᵀΦ and one
// of ΦᵀΦ′ (10 kB each, L1-resident). Either through an order array over the arrays in sample
// order (prefetched), as a solver would read the caller's arrays, or with the arrays copied
// into that order beforehand (not timed), which shows what the matrix's locality alone is worth.
// By block pair the floor's matrix has other bits: it holds ΦᵀΦ and ΦᵀΦ′ in one, and a diagonal
// block takes ΦᵀΦ's terms from samples of every pair (the solver keeps ΦᵀΦ′ apart, where the
// pair order would keep the bits).
enum class FloorOrder { kSample, kBlockInPlace, kBlockCopied, kPairCopied };

// The floor of one solve's accumulation on one thread: the products of every sample's pairs of
// nonzeros added into a k × k matrix, with nothing else (no next-state look-up, no greedy action,
// no solve). The next-state rows are made beforehand and not timed.
// `bits`: the fingerprint of the matrix (by action block each element's terms still come in
// sample order, so the bits are those of sample order).
double scatter_floor(const lspi::Problem& p, const Eigen::VectorXd& w, int repeats, FloorOrder how,
                     std::uint64_t& bits, double& cpu_s) {
  const std::size_t n = p.size();
  const int k = p.feature_count;
  const int block = k / p.action_count;
  FloorSamples f;
  f.index = p.phi_index;
  f.value = p.phi_value;
  f.offset = p.phi_offset;
  std::vector<int> idx(static_cast<std::size_t>(p.max_next_nonzeros));
  std::vector<double> val(idx.size());
  std::vector<int> pair(n);  // a · (actions + 1) + π(s′), or + actions when absorbing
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
    f.next_index.insert(f.next_index.end(), idx.begin(), idx.begin() + c);
    f.next_value.insert(f.next_value.end(), val.begin(), val.begin() + c);
    f.next_offset.push_back(static_cast<std::int64_t>(f.next_index.size()));
    if (p.phi_offset[s] == p.phi_offset[s + 1] ||
        p.phi_index[static_cast<std::size_t>(p.phi_offset[s + 1] - 1)] / block !=
            p.phi_index[static_cast<std::size_t>(p.phi_offset[s])] / block) {
      std::fprintf(stderr, "bench_lstdq: sample %zu is not in one action block\n", s);
      std::exit(1);
    }
    const int a = p.phi_index[static_cast<std::size_t>(p.phi_offset[s])] / block;
    pair[s] = a * (p.action_count + 1) + (c == 0 ? p.action_count : best);
  }
  // A stable order by action block or by block pair.
  std::vector<std::int32_t> order;
  if (how != FloorOrder::kSample) {
    order.resize(n);
    for (std::size_t s = 0; s < n; ++s) order[s] = static_cast<std::int32_t>(s);
    const bool by_pair = how == FloorOrder::kPairCopied;
    std::stable_sort(order.begin(), order.end(), [&](std::int32_t x, std::int32_t y) {
      const int kx = pair[static_cast<std::size_t>(x)], ky = pair[static_cast<std::size_t>(y)];
      return by_pair ? kx < ky : kx / (p.action_count + 1) < ky / (p.action_count + 1);
    });
  }
  if (how == FloorOrder::kBlockCopied || how == FloorOrder::kPairCopied) {
    FloorSamples g;
    for (const std::int32_t t : order) {
      const auto s = static_cast<std::size_t>(t);
      g.index.insert(g.index.end(), f.index.begin() + f.offset[s],
                     f.index.begin() + f.offset[s + 1]);
      g.value.insert(g.value.end(), f.value.begin() + f.offset[s],
                     f.value.begin() + f.offset[s + 1]);
      g.offset.push_back(static_cast<std::int64_t>(g.index.size()));
      g.next_index.insert(g.next_index.end(), f.next_index.begin() + f.next_offset[s],
                          f.next_index.begin() + f.next_offset[s + 1]);
      g.next_value.insert(g.next_value.end(), f.next_value.begin() + f.next_offset[s],
                          f.next_value.begin() + f.next_offset[s + 1]);
      g.next_offset.push_back(static_cast<std::int64_t>(g.next_index.size()));
    }
    f = std::move(g);
    order.clear();
  }
  std::vector<double> M(static_cast<std::size_t>(k) * k);
  return best_of(
      repeats,
      [&] {
        if (how == FloorOrder::kBlockInPlace)
          scatter_adds<true, true>(f, k, order, M);
        else
          scatter_adds<false, false>(f, k, order, M);
        bits = fingerprint(M.data(), M.size());
      },
      &cpu_s);
}

int main(int argc, char** argv) {
  std::string dir = std::string(ACTIVESENSE_TEST_DATA_DIR) + "/lstdq-synthetic";
  // --repeats N: best of N (default 5) for the 200,000-sample figures; --solve-only: skip the
  // 1,000,000-sample LSPI iteration (for many quick interleaved rounds on a noisy machine).
  int repeats = 5;
  bool solve_only = false, floors_too = true;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help") {
      std::printf(
          "usage: bench_lstdq [DATA_DIR] [--repeats N] [--solve-only] [--no-floor]\n"
          "  the solve with the vector kernels (where the CPU has them) and with the scalar\n"
          "  loop alone, each with its weights' fingerprint; --no-floor skips the floor lines\n");
      return 0;
    }
    if (a == "--solve-only") {
      solve_only = true;
    } else if (a == "--no-floor") {
      floors_too = false;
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
  const std::pair<FloorOrder, const char*> floors[] = {
      {FloorOrder::kSample, "in sample order"},
      {FloorOrder::kBlockInPlace, "by action block, read in place"},
      {FloorOrder::kBlockCopied, "by action block, copied into that order"},
      {FloorOrder::kPairCopied, "by block pair (a, pi(s')), copied into that order"}};
  for (const auto& [how, name] : floors) {
    if (!floors_too) break;
    std::uint64_t bits = 0;
    double floor_cpu_s = 0;
    const double floor_s =
        scatter_floor(data->problem, data->policy_weights, repeats, how, bits, floor_cpu_s);
    std::printf(
        "floor %s: the scattered adds alone, 200000 samples, 1 thread: %.4f s, CPU %.4f s "
        "(matrix %016llx)\n",
        name, floor_s, floor_cpu_s, static_cast<unsigned long long>(bits));
  }
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  for (const bool vector_rows : {true, false})
  for (int threads : {1, cores}) {
    lspi::Options o;
    o.threads = threads;
    o.vector_rows = vector_rows;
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
          bits = fingerprint(s->weights.data(), static_cast<std::size_t>(s->weights.size()));
        },
        &cpu_s);
    if (!failed.empty()) {
      std::fprintf(stderr, "bench_lstdq: %s\n", failed.c_str());
      return 1;
    }
    std::printf(
        "lstdq 200000 samples, %s, %d thread(s): %.4f s, CPU %.4f s (relative error %.1e, "
        "weights %016llx)\n",
        vector_rows ? "vector rows" : "scalar rows", threads, t, cpu_s, rel,
        static_cast<unsigned long long>(bits));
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
