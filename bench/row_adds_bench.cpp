// What one read-modify-write of LSTDQ's sums costs by its width, on this CPU: the products of a
// sample added into 12 rows of a 324 x 324 matrix, scattered (scalar, as lspi.cpp does) or as a
// dense run of columns 2, 4 or 8 at a time (the zeros between the 12 entries included). Issue
// #18 asked whether vectors could take LSTDQ below the scattered adds' floor: only if a vector's
// store costs less than its width in scalar stores. Samples are synthetic (fixed seed): rows and
// columns 12 of 36 in one of nine blocks, like tests/data/lstdq-synthetic.
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <string>
#include <vector>

namespace {

constexpr int kFeatures = 324, kStride = 328, kBlock = 36, kNonzeros = 12;

struct Samples {
  std::vector<int> row, column;  // kNonzeros each, ascending within a block
  std::vector<double> value;
  int n = 0;
};

Samples make_samples(int n, bool grouped, std::uint32_t seed) {
  std::mt19937 rng(seed);
  Samples s;
  s.n = n;
  s.row.resize(static_cast<std::size_t>(n) * kNonzeros);
  s.column.resize(s.row.size());
  s.value.resize(s.row.size());
  std::vector<int> row_block(n), column_block(n);
  for (int i = 0; i < n; ++i) {
    row_block[i] = static_cast<int>(rng() % 9);
    column_block[i] = static_cast<int>(rng() % 9);
  }
  // Grouped: samples in order of their row block, as if summed block by block (L1-resident rows).
  if (grouped) std::sort(row_block.begin(), row_block.end());
  std::vector<int> pick(kBlock);
  const auto choose = [&](int block, int* out) {
    for (int q = 0; q < kBlock; ++q) pick[q] = q;
    std::shuffle(pick.begin(), pick.end(), rng);
    std::sort(pick.begin(), pick.begin() + kNonzeros);
    for (int e = 0; e < kNonzeros; ++e) out[e] = block * kBlock + pick[e];
  };
  std::uniform_real_distribution<double> value(0.5, 1.5);
  for (int i = 0; i < n; ++i) {
    choose(row_block[i], &s.row[static_cast<std::size_t>(i) * kNonzeros]);
    choose(column_block[i], &s.column[static_cast<std::size_t>(i) * kNonzeros]);
    for (int e = 0; e < kNonzeros; ++e) s.value[static_cast<std::size_t>(i) * kNonzeros + e] = value(rng);
  }
  return s;
}

void sum_scattered(double* P, const Samples& s) {
  for (int i = 0; i < s.n; ++i) {
    const int* row = &s.row[static_cast<std::size_t>(i) * kNonzeros];
    const int* column = &s.column[static_cast<std::size_t>(i) * kNonzeros];
    const double* v = &s.value[static_cast<std::size_t>(i) * kNonzeros];
    for (int e = 0; e < kNonzeros; ++e) {
      double* r = P + static_cast<std::size_t>(row[e]) * kStride;
      for (int q = 0; q < kNonzeros; ++q) r[column[q]] += v[e] * v[q];
    }
  }
}

// lspi.cpp's loop: four rows at a time, each of ψ's entries read once for the four.
void sum_scattered_four_rows(double* P, const Samples& s) {
  for (int i = 0; i < s.n; ++i) {
    const int* row = &s.row[static_cast<std::size_t>(i) * kNonzeros];
    const int* column = &s.column[static_cast<std::size_t>(i) * kNonzeros];
    const double* v = &s.value[static_cast<std::size_t>(i) * kNonzeros];
    for (int e = 0; e < kNonzeros; e += 4) {
      double* r0 = P + static_cast<std::size_t>(row[e]) * kStride;
      double* r1 = P + static_cast<std::size_t>(row[e + 1]) * kStride;
      double* r2 = P + static_cast<std::size_t>(row[e + 2]) * kStride;
      double* r3 = P + static_cast<std::size_t>(row[e + 3]) * kStride;
      for (int q = 0; q < kNonzeros; ++q) {
        const int c = column[q];
        const double x = v[q];
        r0[c] += v[e] * x;
        r1[c] += v[e + 1] * x;
        r2[c] += v[e + 2] * x;
        r3[c] += v[e + 3] * x;
      }
    }
  }
}

#if defined(__x86_64__)
// The dense run: columns from the vector holding the first entry to the last entry's, zeros
// between; W doubles per read-modify-write. The target attribute lets one binary hold all widths.
template <int W>
__attribute__((target("avx512f"))) void sum_dense(double* P, const Samples& s) {
  using V [[gnu::vector_size(W * sizeof(double))]] = double;
  alignas(64) double dense[kStride];
  for (int i = 0; i < s.n; ++i) {
    const int* row = &s.row[static_cast<std::size_t>(i) * kNonzeros];
    const int* column = &s.column[static_cast<std::size_t>(i) * kNonzeros];
    const double* v = &s.value[static_cast<std::size_t>(i) * kNonzeros];
    const int lo = column[0] / W * W;
    const int width = (column[kNonzeros - 1] - lo + W) / W * W;
    std::fill_n(dense, width, 0.0);
    for (int q = 0; q < kNonzeros; ++q) dense[column[q] - lo] = v[q];
    for (int e = 0; e < kNonzeros; ++e) {
      double* r = P + static_cast<std::size_t>(row[e]) * kStride + lo;
      for (int q = 0; q < width; q += W) {
        V x, d;
        std::memcpy(&x, r + q, sizeof x);
        std::memcpy(&d, dense + q, sizeof d);
        x += v[e] * d;
        std::memcpy(r + q, &x, sizeof x);
      }
    }
  }
}

#endif

// Best CPU time of `repeats` sums into a zeroed matrix; the matrix of the last is left in `sums`.
double cpu_ms(void (*sum)(double*, const Samples&), const Samples& s, int repeats,
              std::vector<double>& sums) {
  std::vector<double> storage(static_cast<std::size_t>(kFeatures) * kStride + 8);
  auto* P = reinterpret_cast<double*>((reinterpret_cast<std::uintptr_t>(storage.data()) + 63) /
                                      64 * 64);
  double best = 1e300;
  for (int r = 0; r < repeats; ++r) {
    std::fill(storage.begin(), storage.end(), 0.0);
    const std::clock_t t0 = std::clock();
    sum(P, s);
    best = std::min(best, 1e3 * static_cast<double>(std::clock() - t0) / CLOCKS_PER_SEC);
  }
  sums.assign(P, P + static_cast<std::size_t>(kFeatures) * kStride);
  return best;
}

}  // namespace

int main(int argc, char** argv) {
  int n = 200000, repeats = 5;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help") {
      std::printf(
          "usage: bench_row_adds [--samples N] [--repeats N]\n"
          "  CPU time of summing N samples' 144 products into a 324 x 324 matrix, scattered\n"
          "  (scalar) and as dense runs 2/4/8 doubles at a time, in sample order and grouped by\n"
          "  row block; per add, ns. Best of --repeats.\n");
      return 0;
    }
    if ((a == "--samples" || a == "--repeats") && i + 1 == argc) {
      std::fprintf(stderr, "bench_row_adds: %s wants a number\n", a.c_str());
      return 2;
    }
    if (a == "--samples" || a == "--repeats") {
      char* end = nullptr;
      const long v = std::strtol(argv[++i], &end, 10);
      const long hi = a == "--samples" ? 2'000'000 : 1000;  // 2 M samples: ~400 MB
      if (end == argv[i] || *end != '\0' || v < 1 || v > hi) {
        std::fprintf(stderr, "bench_row_adds: %s wants 1 to %ld, not '%s'\n", a.c_str(), hi,
                     argv[i]);
        return 2;
      }
      (a == "--samples" ? n : repeats) = static_cast<int>(v);
    } else {
      std::fprintf(stderr, "bench_row_adds: unknown argument '%s' (see --help)\n", a.c_str());
      return 2;
    }
  }
#if defined(__x86_64__)
  const bool avx512 = __builtin_cpu_supports("avx512f");
#else
  const bool avx512 = false;
#endif
  for (const bool grouped : {false, true}) {
    const Samples s = make_samples(n, grouped, 324200);
    const double adds = static_cast<double>(n) * kNonzeros * kNonzeros;
    std::vector<double> scattered_sums, sums;
    const double scalar = cpu_ms(sum_scattered, s, repeats, scattered_sums);
    std::printf("%s: scattered scalar adds %.2f ms (%.3f ns per product)\n",
                grouped ? "grouped by row block" : "sample order", scalar, 1e6 * scalar / adds);
    const double four = cpu_ms(sum_scattered_four_rows, s, repeats, sums);
    std::printf("  scattered, four rows at a time (lspi.cpp's loop) %.2f ms (%.2f x; bits %s)\n",
                four, four / scalar,
                std::memcmp(sums.data(), scattered_sums.data(), sums.size() * sizeof(double)) == 0
                    ? "equal"
                    : "DIFFER");
    if (!avx512) {
      std::printf("  (no AVX-512F here: the dense widths are not run)\n");
      continue;
    }
#if defined(__x86_64__)
    const std::pair<int, void (*)(double*, const Samples&)> widths[] = {
        {2, sum_dense<2>}, {4, sum_dense<4>}, {8, sum_dense<8>}};
    for (const auto& [w, sum] : widths) {
      const double ms = cpu_ms(sum, s, repeats, sums);
      const bool same = std::memcmp(sums.data(), scattered_sums.data(),
                                    sums.size() * sizeof(double)) == 0;
      std::printf("  dense runs %d at a time %.2f ms (%.2f x the scattered; matrix bits %s)\n", w,
                  ms, ms / scalar, same ? "equal" : "DIFFER");
    }
#endif
  }
  return 0;
}
