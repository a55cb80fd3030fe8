// LSTDQ / LSPI; see lspi.hpp.
#include "lspi/lspi.hpp"

#include <algorithm>
#include <climits>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cmath>
#include <string>
#include <thread>

#include "lspi/dense_rows.hpp"

namespace activesense::lspi {
namespace {

template <class F>
void parallel(int threads, F&& f) {
  if (threads <= 1) {
    f(0);
    return;
  }
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back([&, t] { f(t); });
  f(0);
  for (auto& th : pool) th.join();
}

// Samples are summed in this many fixed chunks, each into a matrix of its own, and the chunks are
// added in order: the bits do not depend on the thread count, and that count is useful up to the
// chunk count. Two: this machine's cores (more chunks cost more in zeroing and adding partial
// matrices than they save; measured with 8).
constexpr int kSampleChunks = 2;

// A sample's row vector ψ: its nonzero entries, either the sample's own arrays or a buffer.
struct Row {
  const int* index;
  const double* value;
  int count;
};

// Adds u_e ψᵀ into row phi_index[e] of P for the entries e of φ (count of them), from ψ's entry
// `first` on for kUpperOnly (ψ is then φ itself: row e takes q ≥ e only). With distinct_rows
// (φ's indices all differ) four rows are done at once, reading each ψ entry once for all four:
// every entry of P still receives its products in the same order (rows differ, and each row's
// products come in q order), so the bits are those of the row-by-row loop.
template <bool kUpperOnly>
inline void add_products(double* P, std::size_t k, const int* phi_index, const double* phi_value, int count,
                         const Row& v, bool distinct_rows) {
  int e = 0;
  if (distinct_rows)
    for (; e + 4 <= count; e += 4) {
      // Offsets of the four rows: each product is then one address (column pointer + offset).
      const std::size_t o0 = static_cast<std::size_t>(phi_index[e]) * k,
                        o1 = static_cast<std::size_t>(phi_index[e + 1]) * k,
                        o2 = static_cast<std::size_t>(phi_index[e + 2]) * k,
                        o3 = static_cast<std::size_t>(phi_index[e + 3]) * k;
      const double u0 = phi_value[e], u1 = phi_value[e + 1], u2 = phi_value[e + 2],
                   u3 = phi_value[e + 3];
      int q = 0;
      if constexpr (kUpperOnly) {
        // The triangle's corner: row e + j starts at entry e + j.
        for (int j = 0; j < 3; ++j) {
          double* column = P + v.index[e + j];
          const double x = v.value[e + j];
          column[o0] += u0 * x;
          if (j >= 1) column[o1] += u1 * x;
          if (j >= 2) column[o2] += u2 * x;
        }
        q = e + 3;
      }
      for (; q < v.count; ++q) {
        double* column = P + v.index[q];
        const double x = v.value[q];
        column[o0] += u0 * x;
        column[o1] += u1 * x;
        column[o2] += u2 * x;
        column[o3] += u3 * x;
      }
    }
  for (; e < count; ++e) {
    const double u = phi_value[e];
    double* row = P + static_cast<std::size_t>(phi_index[e]) * k;
    for (int q = kUpperOnly ? e : 0; q < v.count; ++q) row[v.index[q]] += u * v.value[q];
  }
}

// The widest vector kernel this CPU runs (dense_rows.hpp), or none.
struct DenseKernel {
  dense::AddRows add_rows = nullptr;
  int width = 0;
};

DenseKernel dense_kernel(bool wanted) {
  if (std::getenv("LSPI_OFF") != nullptr) wanted = false;
#if ACTIVESENSE_LSPI_VECTOR_ROWS
  if (wanted && std::getenv("LSPI_W4") == nullptr && __builtin_cpu_supports("avx512f"))
    return {dense::avx512::add_rows, dense::avx512::kWidth};
  if (wanted && __builtin_cpu_supports("avx2")) return {dense::avx2::add_rows, dense::avx2::kWidth};
#else
  (void)wanted;
#endif
  return {};
}

// Lays ψ out densely over whole vectors of the kernel's width when that pays: ψ strictly
// ascending (no column twice, which the dense sum would merge), every value of ψ and of φ
// finite (u·0 of an infinite u would be NaN where the sparse loop adds nothing), and its run of
// columns at most one vector per entry of ψ (then the kernel's vector adds are no more than the
// sparse loop's scalar ones). The run is moved left where it would pass the row's end.
bool lay_out_dense(const Row& v, const double* phi_value, int count, int k, int width_of_vector,
                   double* buffer, dense::DenseRow& out) {
  if (v.count == 0) return false;
  for (int q = 1; q < v.count; ++q)
    if (v.index[q] <= v.index[q - 1]) return false;
  const int lo = v.index[0] / width_of_vector * width_of_vector;
  const int span = v.index[v.count - 1] - lo + 1;
  const int width = (span + width_of_vector - 1) / width_of_vector * width_of_vector;
  if (lo + width > k || width > width_of_vector * v.count) return false;
  bool finite = true;
  for (int q = 0; q < v.count; ++q) finite &= std::isfinite(v.value[q]);
  for (int e = 0; e < count; ++e) finite &= std::isfinite(phi_value[e]);
  if (!finite) return false;
  std::fill_n(buffer, width, 0.0);
  for (int q = 0; q < v.count; ++q) buffer[v.index[q] - lo] = v.value[q];
  out = {buffer, lo, width};
  return true;
}

// A partition of the features into runs, blocks, such that every φ (or every ψ) of the samples
// lies within one: built from each vector's lowest and highest index, adjacent blocks merged
// while narrower than k / kMaxBlocks (so there are at most kMaxBlocks).
constexpr int kMaxBlocks = 16;
struct Blocks {
  std::vector<std::uint8_t> of;  // feature -> block
  int count = 0;
};

// reach[i]: the highest index of the vectors whose lowest is i (-1 where none starts).
Blocks blocks_of(const std::vector<int>& reach) {
  const int k = static_cast<int>(reach.size());
  const int narrowest = (k + kMaxBlocks - 1) / kMaxBlocks;
  Blocks b;
  b.of.resize(reach.size());
  int end = -1, start = 0;
  for (int i = 0; i < k; ++i) {
    // A new run may start here only where no vector crosses, and is started when the current
    // block is wide enough.
    if (i > end && i - start >= narrowest) {
      ++b.count;
      start = i;
    }
    end = std::max(end, reach[static_cast<std::size_t>(i)]);
    b.of[static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(b.count);
  }
  b.count += 1;
  return b;
}

// Lowers reach[lo] to cover a vector's span (its indices, any order).
void reach_over(const int* index, int count, std::vector<int>& reach) {
  if (count == 0) return;
  int lo = index[0], hi = index[0];
  for (int q = 1; q < count; ++q) {
    lo = std::min(lo, index[q]);
    hi = std::max(hi, index[q]);
  }
  int& r = reach[static_cast<std::size_t>(lo)];
  r = std::max(r, hi);
}

// Sums φ(s)ψᵀ over the samples into M (row-major k × k), where ψ is what row_vector(s, idx, val)
// returns (writing into idx/val if it needs room), chunk by chunk as above. With kUpperOnly, ψ
// must be φ itself with strictly ascending indices, and only M's upper triangle is summed (the
// caller mirrors it): ΦᵀΦ is symmetric, so half its products are repeats. distinct_rows: every
// φ lists each feature once (see add_products). kernel: where a sample's ψ is narrow, it is
// added a vector at a time instead (same bits; lay_out_dense).
//
// grouped (row blocks of φ, and column blocks of ψ unless kUpperOnly; nullptr: sample order):
// an entry (i, j) takes terms only from samples whose φ lies in i's block and ψ in j's, so the
// samples are summed grouped by that pair, each group in sample order (a queue per pair, summed
// when full): every entry gets its terms in sample order, the same bits, while the pair's rows of
// the matrix stay in the L1 cache. Needs row_vector's rows to outlive the run they were made in.
template <bool kUpperOnly = false, class RowVector>
void accumulate_outer(const Problem& p, int widest_phi, int max_nonzeros, int threads,
                      bool distinct_rows, DenseKernel kernel, const Blocks* row_blocks, const Blocks* column_blocks,
                      std::vector<std::vector<double>>& partial, std::vector<double>& M,
                      RowVector row_vector) {
  const auto t0 = std::chrono::steady_clock::now();
  struct Done { std::chrono::steady_clock::time_point t0; ~Done() { if (std::getenv("LSPI_DEBUG")) std::fprintf(stderr, "acc %d %.2f ms\n", (int)kUpperOnly, std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count()); } } done{t0};
  const int k = p.feature_count;
  const std::size_t n = p.size();
  const std::size_t kk = static_cast<std::size_t>(k) * k;
  // Each chunk's matrix rows start on a cache line (64-byte aligned, the row length padded to
  // whole lines): a vector kernel's adds then never straddle two lines.
  const std::size_t stride = (static_cast<std::size_t>(k) + 7) / 8 * 8;
  const auto rows_of = [](std::vector<double>& P) {
    const auto at = reinterpret_cast<std::uintptr_t>(P.data());
    return P.data() + ((64 - at % 64) % 64) / sizeof(double);
  };
  partial.resize(kSampleChunks);
  const int used = std::min(threads, kSampleChunks);
  parallel(used, [&](int t) {
    // Row vectors are made for a run of samples first, then summed: their lookups (cache misses
    // into the caller's feature tables) overlap instead of stalling the sums one by one.
    constexpr std::size_t kRun = 64;
    const std::size_t width = static_cast<std::size_t>(std::max(1, max_nonzeros));
    std::vector<int> idx(kRun * width);
    std::vector<double> val(kRun * width);
    std::vector<Row> rows(kRun);
    std::vector<double> dense_psi(kernel.add_rows != nullptr ? static_cast<std::size_t>(k) : 0);
    double* P = nullptr;
    const auto add_sample = [&](const int* phi_index, const double* phi_value, int count,
                                const Row& v) {
      dense::DenseRow psi{};
      if (kernel.add_rows != nullptr &&
          lay_out_dense(v, phi_value, count, static_cast<int>(stride), kernel.width,
                        dense_psi.data(), psi))
        kernel.add_rows(P, static_cast<int>(stride), phi_index, phi_value, count, psi, kUpperOnly);
      else
        add_products<kUpperOnly>(P, stride, phi_index, phi_value, count, v, distinct_rows);
    };
    // The groups' queues, kQueue samples each: a copy of the sample's φ (read again from the
    // caller's arrays when the queue is summed, it would have left the caches) and its row.
    constexpr std::size_t kQueue = 16;
    const std::size_t columns =
        column_blocks != nullptr ? static_cast<std::size_t>(column_blocks->count) : 1;
    const std::size_t groups =
        row_blocks != nullptr ? static_cast<std::size_t>(row_blocks->count) * columns : 0;
    const std::size_t phi_width = static_cast<std::size_t>(widest_phi);
    std::vector<int> queued_index(groups * kQueue * phi_width);
    std::vector<double> queued_value(queued_index.size());
    std::vector<int> queued_count(groups * kQueue);
    std::vector<Row> queued_row(groups * kQueue);
    std::vector<std::uint32_t> queued(groups, 0);
    // A queue's dense rows are all laid out before any is summed: a vector load of a row just
    // written entry by entry would wait for those stores to reach the cache.
    const std::size_t dense_width = stride;
    std::vector<double> queue_dense(kernel.add_rows != nullptr ? kQueue * dense_width : 0);
    std::vector<dense::DenseRow> queue_psi(kQueue);
    std::vector<std::uint8_t> queue_is_dense(kQueue);
    const auto flush = [&](std::size_t g) {
      const std::size_t base = g * kQueue;
      for (std::size_t q = 0; q < queued[g]; ++q)
        queue_is_dense[q] =
            kernel.add_rows != nullptr &&
            lay_out_dense(queued_row[base + q], queued_value.data() + (base + q) * phi_width,
                          queued_count[base + q], static_cast<int>(stride), kernel.width,
                          queue_dense.data() + q * dense_width, queue_psi[q]);
      for (std::size_t q = 0; q < queued[g]; ++q) {
        const int* phi_index = queued_index.data() + (base + q) * phi_width;
        const double* phi_value = queued_value.data() + (base + q) * phi_width;
        if (queue_is_dense[q])
          kernel.add_rows(P, static_cast<int>(stride), phi_index, phi_value, queued_count[base + q],
                          queue_psi[q], kUpperOnly);
        else
          add_products<kUpperOnly>(P, stride, phi_index, phi_value, queued_count[base + q],
                                   queued_row[base + q], distinct_rows);
      }
      queued[g] = 0;
    };
    for (int c = t; c < kSampleChunks; c += used) {
      partial[c].assign(k * stride + 8, 0.0);
      P = rows_of(partial[c]);
      const std::size_t s0 = n * c / kSampleChunks, s1 = n * (c + 1) / kSampleChunks;
      for (std::size_t r0 = s0; r0 < s1; r0 += kRun) {
        const std::size_t r1 = std::min(s1, r0 + kRun);
        for (std::size_t s = r0; s < r1; ++s)
          rows[s - r0] =
              row_vector(s, idx.data() + (s - r0) * width, val.data() + (s - r0) * width);
        for (std::size_t s = r0; s < r1; ++s) {
          const Row& v = rows[s - r0];
          const std::int64_t e0 = p.phi_offset[s];
          const int count = static_cast<int>(p.phi_offset[s + 1] - e0);
          if (v.count == 0 || count == 0) continue;
          const int* phi_index = p.phi_index.data() + e0;
          const double* phi_value = p.phi_value.data() + e0;
          if (groups == 0) {
            add_sample(phi_index, phi_value, count, v);
            continue;
          }
          std::size_t g = row_blocks->of[static_cast<std::size_t>(phi_index[0])];
          if (column_blocks != nullptr)
            g = g * columns + column_blocks->of[static_cast<std::size_t>(v.index[0])];
          const std::size_t q = g * kQueue + queued[g];
          std::copy_n(phi_index, count, queued_index.data() + q * phi_width);
          std::copy_n(phi_value, count, queued_value.data() + q * phi_width);
          queued_count[q] = count;
          queued_row[q] = v;
          if (++queued[g] == kQueue) flush(g);
        }
      }
      for (std::size_t g = 0; g < groups; ++g) flush(g);
    }
  });
  M.resize(kk);
  for (int c = 0; c < kSampleChunks; ++c) {
    const double* P = rows_of(partial[c]);
    for (std::size_t i = 0; i < static_cast<std::size_t>(k); ++i)
      for (std::size_t j = 0; j < static_cast<std::size_t>(k); ++j)
        M[i * k + j] = c == 0 ? P[i * stride + j] : M[i * k + j] + P[i * stride + j];
  }
}

constexpr std::uint16_t kAbsorbing = 0xffff;

// Samples that share a next state (the same id) share its greedy action, so it is computed once
// per distinct next state: `distinct` lists them, `slot[s]` is sample s's entry (or -1 when
// absorbing). Ids spread too wide for a direct table are not merged (each sample its own slot).
struct NextStates {
  std::vector<std::int64_t> distinct;
  std::vector<std::int32_t> slot;
};

NextStates distinct_next_states(const Problem& p) {
  NextStates m;
  const std::size_t n = p.size();
  m.slot.assign(n, -1);
  std::int64_t lo = INT64_MAX, hi = INT64_MIN;
  for (std::size_t s = 0; s < n; ++s)
    if (!p.absorbing[s]) {
      lo = std::min(lo, p.next_state[s]);
      hi = std::max(hi, p.next_state[s]);
    }
  if (lo > hi) return m;
  // Unsigned: ids may span more than an int64 difference holds.
  const std::uint64_t span = static_cast<std::uint64_t>(hi) - static_cast<std::uint64_t>(lo);
  const bool direct = span < 4 * static_cast<std::uint64_t>(n);
  std::vector<std::int32_t> slot_of(direct ? static_cast<std::size_t>(span) + 1 : 0, -1);
  for (std::size_t s = 0; s < n; ++s) {
    if (p.absorbing[s]) continue;
    const std::int64_t id = p.next_state[s];
    std::int32_t* known =
        direct ? &slot_of[static_cast<std::uint64_t>(id) - static_cast<std::uint64_t>(lo)]
               : nullptr;
    if (known != nullptr && *known >= 0) {
      m.slot[s] = *known;
      continue;
    }
    m.slot[s] = static_cast<std::int32_t>(m.distinct.size());
    if (known != nullptr) *known = m.slot[s];
    m.distinct.push_back(id);
  }
  return m;
}

// The greedy action of w in every sample's next state (ties to the lowest action), or
// kAbsorbing. When next states are shared (fewer distinct ones than samples; NextRows), the row
// φ(s′, π(s′)) of each distinct one is kept too, and the sums read it from there. Otherwise only
// the action is kept: φ(s′, π(s′)) is recomputed where it is summed, since materialising it for
// all samples (144 MB at a million) cost more in page faults and memory traffic than the
// recomputation.
struct NextRows {
  bool kept = false;
  int width = 0;
  std::vector<int> index;  // distinct state j's row: [j * width, j * width + count[j])
  std::vector<double> value;
  std::vector<int> count;
};

void greedy_actions(const Problem& p, const NextStates& next, const Eigen::VectorXd& w, int threads,
                    std::vector<std::uint16_t>& distinct_best, std::vector<std::uint16_t>& best,
                    NextRows& rows) {
  const std::size_t d = next.distinct.size();
  distinct_best.resize(d);
  // Kept when a row serves two samples or more on average: then the table is at most half the
  // size that materialising per sample would take.
  rows.kept = 2 * d <= p.size();
  rows.width = p.max_next_nonzeros;
  if (rows.kept) {
    rows.index.resize(d * static_cast<std::size_t>(rows.width));
    rows.value.resize(rows.index.size());
    rows.count.resize(d);
  }
  parallel(threads, [&](int t) {
    // Two buffers: the best action's row so far, and the one being tried.
    std::vector<int> idx(2 * static_cast<std::size_t>(p.max_next_nonzeros));
    std::vector<double> val(idx.size());
    // Contiguous blocks: interleaved entries made the threads share cache lines of the outputs.
    const std::size_t j0 = d * t / threads, j1 = d * (t + 1) / threads;
    for (std::size_t j = j0; j < j1; ++j) {
      double best_q = -INFINITY;
      distinct_best[j] = 0;
      int best_buffer = 0, best_count = 0;
      for (int a = 0; a < p.action_count; ++a) {
        const int buffer = a == 0 ? 0 : 1 - best_buffer;
        int* bi = idx.data() + buffer * p.max_next_nonzeros;
        double* bv = val.data() + buffer * p.max_next_nonzeros;
        const int c = p.next_features(next.distinct[j], a, bi, bv);
        double q = 0.0;
        for (int i = 0; i < c; ++i) q += w[bi[i]] * bv[i];
        if (a == 0) best_count = c;  // action 0 stands even if no q beats -inf (NaN)
        if (q > best_q) {            // strict: ties stay with the lowest action
          best_q = q;
          distinct_best[j] = static_cast<std::uint16_t>(a);
          best_buffer = buffer;
          best_count = c;
        }
      }
      if (rows.kept) {
        const std::size_t at = j * static_cast<std::size_t>(rows.width);
        std::copy_n(idx.data() + best_buffer * p.max_next_nonzeros, best_count,
                    rows.index.data() + at);
        std::copy_n(val.data() + best_buffer * p.max_next_nonzeros, best_count,
                    rows.value.data() + at);
        rows.count[j] = best_count;
      }
    }
  });
  if (rows.kept) return;  // the sums read the rows by slot
  best.resize(p.size());
  for (std::size_t s = 0; s < best.size(); ++s)
    best[s] = next.slot[s] < 0 ? kAbsorbing : distinct_best[static_cast<std::size_t>(next.slot[s])];
}

// What validate finds on its way that the fixed part needs.
struct Scan {
  int widest = 1;          // the most nonzeros of one φ (at least 1)
  bool ascending = false;  // every φ lists its features in strictly ascending order
};

Status validate(const Problem& p, Scan& scan) {
  if (p.feature_count <= 0 || p.action_count <= 0)
    return error_status("feature and action counts must be positive");
  const std::size_t n = p.size();
  if (p.phi_offset.size() != n + 1 || p.absorbing.size() != n || p.next_state.size() != n)
    return error_status("sample arrays have inconsistent lengths");
  if (n == 0) return error_status("no samples");
  if (n > static_cast<std::size_t>(INT32_MAX)) return error_status("more than 2^31 - 1 samples");
  if (p.phi_offset[0] != 0 || p.phi_index.size() != p.phi_value.size() ||
      p.phi_offset[n] != static_cast<std::int64_t>(p.phi_index.size()))
    return error_status("feature offsets do not match the feature arrays");
  for (std::size_t s = 0; s < n; ++s)
    if (p.phi_offset[s + 1] < p.phi_offset[s])
      return error_status("feature offsets decrease at sample " + std::to_string(s));
  // One pass over the indices (9.6 MB at 200,000 samples: memory-bound, so one pass, not two)
  // for their range and their steps down, in a loop without exits or branches that the
  // compiler vectorises; the offender is looked for only when there is one. φ is ascending
  // when every step down falls where a sample starts.
  const int* index = p.phi_index.data();
  const std::int64_t entries = p.phi_offset[n];
  int lo = entries > 0 ? index[0] : 0, hi = lo;
  std::int64_t steps_down = 0;
  for (std::int64_t e = 1; e < entries; ++e) {
    lo = std::min(lo, index[e]);
    hi = std::max(hi, index[e]);
    steps_down += index[e - 1] >= index[e];
  }
  if (lo < 0 || hi >= p.feature_count)
    for (std::int64_t e = 0; e < entries; ++e)
      if (index[e] < 0 || index[e] >= p.feature_count)
        return error_status("feature index " + std::to_string(index[e]) + " out of range");
  if (!p.next_features || p.max_next_nonzeros <= 0)
    return error_status("next_features callback missing");
  scan.widest = 1;
  for (std::size_t s = 0; s < n; ++s) {
    const std::int64_t e0 = p.phi_offset[s], e1 = p.phi_offset[s + 1];
    scan.widest = std::max(scan.widest, static_cast<int>(e1 - e0));
    if (e0 > 0 && e0 < e1) steps_down -= index[e0 - 1] >= index[e0];
  }
  scan.ascending = steps_down == 0;
  return ok_status();
}

// The policy-independent part: C = ΦᵀΦ, b = Φᵀr and the distinct next states.
struct Fixed {
  std::vector<double> C;
  Blocks row_blocks;  // of the φ
  int widest = 1;      // the most nonzeros of one φ
  bool ascending = true;  // every φ lists its features in strictly ascending order
  Eigen::VectorXd b;
  NextStates next;
};

// Buffers reused across the iterations of one LSPI call (fresh large allocations cost page
// faults every iteration).
struct Workspace {
  std::vector<double> D;
  std::vector<std::uint16_t> distinct_best, best_action;
  NextRows next_rows;
  std::vector<std::vector<double>> partial;
};

Fixed fixed_part(const Problem& p, const Scan& scan, int threads, DenseKernel kernel,
                 Workspace& ws) {
  Fixed f;
  const int widest = scan.widest;
  const bool ascending = scan.ascending;
  const auto own_row = [&](std::size_t s, int*, double*) {
    const std::int64_t e0 = p.phi_offset[s];
    return Row{p.phi_index.data() + e0, p.phi_value.data() + e0,
               static_cast<int>(p.phi_offset[s + 1] - e0)};
  };
  const int k = p.feature_count;
  {
    std::vector<int> reach(static_cast<std::size_t>(k), -1);
    for (std::size_t s = 0; s < p.size(); ++s)
      reach_over(p.phi_index.data() + p.phi_offset[s],
                 static_cast<int>(p.phi_offset[s + 1] - p.phi_offset[s]), reach);
    f.row_blocks = blocks_of(reach);
    if (std::getenv("LSPI_DEBUG")) std::fprintf(stderr, "row blocks %d\n", f.row_blocks.count);
  }
  if (ascending) {
    // Every pair of distinct features of a sample lands above the diagonal exactly once, so the
    // mirrored sums are bit for bit what the full sum would give.
    accumulate_outer<true>(p, widest, widest, threads, true, kernel, &f.row_blocks, nullptr, ws.partial,
                           f.C, own_row);
    for (int i = 0; i < k; ++i)
      for (int j = 0; j < i; ++j)
        f.C[static_cast<std::size_t>(i) * k + j] = f.C[static_cast<std::size_t>(j) * k + i];
  } else {
    accumulate_outer(p, widest, widest, threads, false, kernel, nullptr, nullptr, ws.partial, f.C,
                     own_row);
  }
  f.ascending = ascending;
  f.widest = widest;
  f.b = Eigen::VectorXd::Zero(k);
  for (std::size_t s = 0; s < p.size(); ++s)
    for (std::int64_t e = p.phi_offset[s]; e < p.phi_offset[s + 1]; ++e)
      f.b[p.phi_index[e]] += p.phi_value[e] * p.reward[s];
  f.next = distinct_next_states(p);
  return f;
}

Result<Solution> evaluate(const Problem& p, const Fixed& fixed, const Eigen::VectorXd& w,
                          const Options& o, const Prior* prior, Workspace& ws) {
  const int k = p.feature_count;
  std::vector<double>& D = ws.D;
  greedy_actions(p, fixed.next, w, o.threads, ws.distinct_best, ws.best_action, ws.next_rows);
  const NextRows& kept = ws.next_rows;
  if (kept.kept) {
    std::vector<int> reach(static_cast<std::size_t>(k), -1);
    for (std::size_t j = 0; j < kept.count.size(); ++j)
      reach_over(kept.index.data() + j * kept.width, kept.count[j], reach);
    const Blocks column_blocks = blocks_of(reach);
    accumulate_outer(p, fixed.widest, 1, o.threads, fixed.ascending, dense_kernel(o.vector_rows),
                     o.vector_rows ? &fixed.row_blocks : nullptr, &column_blocks, ws.partial, D,
                     [&](std::size_t s, int*, double*) {
                       const std::int32_t j = fixed.next.slot[s];
                       if (j < 0) return Row{nullptr, nullptr, 0};
                       const std::size_t at = static_cast<std::size_t>(j) * kept.width;
                       return Row{kept.index.data() + at, kept.value.data() + at,
                                  kept.count[static_cast<std::size_t>(j)]};
                     });
  } else {
    accumulate_outer(p, fixed.widest, p.max_next_nonzeros, o.threads, fixed.ascending,
                     dense_kernel(o.vector_rows), nullptr, nullptr, ws.partial, D,
                     [&](std::size_t s, int* idx, double* val) {
                       const std::uint16_t a = ws.best_action[s];
                       const int c =
                           a == kAbsorbing ? 0 : p.next_features(p.next_state[s], a, idx, val);
                       return Row{idx, val, c};
                     });
  }
  Solution s;
  s.A.resize(k, k);
  for (int i = 0; i < k; ++i)
    for (int j = 0; j < k; ++j) {
      const std::size_t e = static_cast<std::size_t>(i) * k + j;
      s.A(i, j) = fixed.C[e] - o.gamma * D[e];
    }
  s.b = fixed.b;
  if (prior != nullptr) {
    if (prior->A.rows() != k || prior->A.cols() != k || prior->b.size() != k)
      return Result<Solution>::failure("prior A and b must be " + std::to_string(k) +
                                       "-dimensional");
    s.A += prior->A;
    s.b += prior->b;
  }
  Eigen::MatrixXd A = s.A;
  A.diagonal().array() += o.ridge;
  const Eigen::PartialPivLU<Eigen::MatrixXd> lu(A);
  // Eigen's rcond() estimate reports 1 for an exactly singular matrix, so the pivots are checked
  // too.
  const Eigen::VectorXd pivots = lu.matrixLU().diagonal().cwiseAbs();
  const double rcond =
      pivots.maxCoeff() > 0.0 ? std::min(lu.rcond(), pivots.minCoeff() / pivots.maxCoeff()) : 0.0;
  if (!(rcond > 1e-13))
    return Result<Solution>::failure("A is singular (reciprocal condition number " +
                                     std::to_string(rcond) +
                                     "): too few samples for the basis, or add a ridge term");
  s.weights = lu.solve(s.b);
  if (!s.weights.allFinite()) return Result<Solution>::failure("LSTDQ produced non-finite weights");
  return s;
}

}  // namespace

void Problem::add(const int* idx, const double* val, int count, double r, bool is_absorbing,
                  std::int64_t next) {
  phi_index.insert(phi_index.end(), idx, idx + count);
  phi_value.insert(phi_value.end(), val, val + count);
  phi_offset.push_back(static_cast<std::int64_t>(phi_index.size()));
  reward.push_back(r);
  absorbing.push_back(is_absorbing ? 1 : 0);
  next_state.push_back(next);
}

Result<Solution> lstdq(const Problem& p, const Eigen::VectorXd& w, const Options& o,
                       const Prior* prior) {
  Scan scan;
  if (Status v = validate(p, scan); !v) return Result<Solution>::failure(v.error());
  if (w.size() != p.feature_count)
    return Result<Solution>::failure("policy weights have the wrong dimension");
  Options opt = o;
  opt.threads = std::max(1, o.threads);
  Workspace ws;
  const auto ta = std::chrono::steady_clock::now();
  const Fixed fixed = fixed_part(p, scan, opt.threads, dense_kernel(opt.vector_rows), ws);
  const auto tb = std::chrono::steady_clock::now();
  auto s = evaluate(p, fixed, w, opt, prior, ws);
  const auto tc = std::chrono::steady_clock::now();
  if (std::getenv("LSPI_DEBUG")) std::fprintf(stderr, "threads %d fixed %.2f evaluate %.2f\n", opt.threads, std::chrono::duration<double, std::milli>(tb-ta).count(), std::chrono::duration<double, std::milli>(tc-tb).count());
  if (s) s->iterations = 1;
  return s;
}

Result<Solution> lspi(const Problem& p, const Eigen::VectorXd& initial, const Options& o,
                      const Prior* prior) {
  Scan scan;
  if (Status v = validate(p, scan); !v) return Result<Solution>::failure(v.error());
  if (initial.size() != p.feature_count)
    return Result<Solution>::failure("initial weights have the wrong dimension");
  Options opt = o;
  opt.threads = std::max(1, o.threads);
  Workspace ws;
  const Fixed fixed = fixed_part(p, scan, opt.threads, dense_kernel(opt.vector_rows), ws);
  Eigen::VectorXd w = initial;
  Solution last;
  std::vector<double> changes;
  for (int it = 1; it <= opt.max_iterations; ++it) {
    auto s = evaluate(p, fixed, w, opt, prior, ws);
    if (!s) return s;
    const double change = (s->weights - w).norm();
    changes.push_back(change);
    w = s->weights;
    last = std::move(s.value());
    last.iterations = it;
    if (change < opt.tolerance) {
      last.converged = true;
      break;
    }
  }
  last.weight_change = std::move(changes);
  return last;
}

}  // namespace activesense::lspi
