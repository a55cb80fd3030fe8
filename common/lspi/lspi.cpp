// LSTDQ / LSPI; see lspi.hpp.
#include "lspi/lspi.hpp"

#include <algorithm>
#include <climits>
#include <cmath>
#include <string>
#include <thread>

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
inline void add_products(double* P, int k, const int* phi_index, const double* phi_value, int count,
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

// Sums φ(s)ψᵀ over the samples into M (row-major k × k), where ψ is what row_vector(s, idx, val)
// returns (writing into idx/val if it needs room), chunk by chunk as above. With kUpperOnly, ψ
// must be φ itself with strictly ascending indices, and only M's upper triangle is summed (the
// caller mirrors it): ΦᵀΦ is symmetric, so half its products are repeats. distinct_rows: every
// φ lists each feature once (see add_products).
template <bool kUpperOnly = false, class RowVector>
void accumulate_outer(const Problem& p, int max_nonzeros, int threads, bool distinct_rows,
                      std::vector<std::vector<double>>& partial, std::vector<double>& M,
                      RowVector row_vector) {
  const int k = p.feature_count;
  const std::size_t n = p.size();
  const std::size_t kk = static_cast<std::size_t>(k) * k;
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
    for (int c = t; c < kSampleChunks; c += used) {
      std::vector<double>& P = c == 0 ? M : partial[c];
      P.assign(kk, 0.0);
      const std::size_t s0 = n * c / kSampleChunks, s1 = n * (c + 1) / kSampleChunks;
      for (std::size_t r0 = s0; r0 < s1; r0 += kRun) {
        const std::size_t r1 = std::min(s1, r0 + kRun);
        for (std::size_t s = r0; s < r1; ++s)
          rows[s - r0] =
              row_vector(s, idx.data() + (s - r0) * width, val.data() + (s - r0) * width);
        for (std::size_t s = r0; s < r1; ++s) {
          const std::int64_t e0 = p.phi_offset[s];
          add_products<kUpperOnly>(P.data(), k, p.phi_index.data() + e0, p.phi_value.data() + e0,
                                   static_cast<int>(p.phi_offset[s + 1] - e0), rows[s - r0],
                                   distinct_rows);
        }
      }
    }
  });
  for (int c = 1; c < kSampleChunks; ++c) {
    const double* P = partial[c].data();
    for (std::size_t e = 0; e < kk; ++e) M[e] += P[e];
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

Fixed fixed_part(const Problem& p, const Scan& scan, int threads, Workspace& ws) {
  Fixed f;
  const int widest = scan.widest;
  const bool ascending = scan.ascending;
  const auto own_row = [&](std::size_t s, int*, double*) {
    const std::int64_t e0 = p.phi_offset[s];
    return Row{p.phi_index.data() + e0, p.phi_value.data() + e0,
               static_cast<int>(p.phi_offset[s + 1] - e0)};
  };
  const int k = p.feature_count;
  if (ascending) {
    // Every pair of distinct features of a sample lands above the diagonal exactly once, so the
    // mirrored sums are bit for bit what the full sum would give.
    accumulate_outer<true>(p, widest, threads, true, ws.partial, f.C, own_row);
    for (int i = 0; i < k; ++i)
      for (int j = 0; j < i; ++j)
        f.C[static_cast<std::size_t>(i) * k + j] = f.C[static_cast<std::size_t>(j) * k + i];
  } else {
    accumulate_outer(p, widest, threads, false, ws.partial, f.C, own_row);
  }
  f.ascending = ascending;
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
  if (kept.kept)
    accumulate_outer(p, 1, o.threads, fixed.ascending, ws.partial, D,
                     [&](std::size_t s, int*, double*) {
                       const std::int32_t j = fixed.next.slot[s];
                       if (j < 0) return Row{nullptr, nullptr, 0};
                       const std::size_t at = static_cast<std::size_t>(j) * kept.width;
                       const int count = kept.count[static_cast<std::size_t>(j)];
                       // Rows are read out of order from a table larger than L2 (1.4 MB for the
                       // synthetic set's 10,000 next states): fetched as the run's rows are made,
                       // they arrive while the run's earlier samples are summed (5 % of the solve,
                       // docs/speed-2026-12-24-lstdq.md).
                       if (count > 0) {
                         __builtin_prefetch(kept.index.data() + at);
                         __builtin_prefetch(kept.index.data() + at + count - 1);
                         __builtin_prefetch(kept.value.data() + at);
                         __builtin_prefetch(kept.value.data() + at + count / 2);
                         __builtin_prefetch(kept.value.data() + at + count - 1);
                       }
                       return Row{kept.index.data() + at, kept.value.data() + at, count};
                     });
  else
    accumulate_outer(p, p.max_next_nonzeros, o.threads, fixed.ascending, ws.partial, D,
                     [&](std::size_t s, int* idx, double* val) {
                       const std::uint16_t a = ws.best_action[s];
                       const int c =
                           a == kAbsorbing ? 0 : p.next_features(p.next_state[s], a, idx, val);
                       return Row{idx, val, c};
                     });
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
  const Fixed fixed = fixed_part(p, scan, opt.threads, ws);
  auto s = evaluate(p, fixed, w, opt, prior, ws);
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
  const Fixed fixed = fixed_part(p, scan, opt.threads, ws);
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
