// LSTDQ / LSPI; see lspi.hpp.
#include "lspi/lspi.hpp"

#include <algorithm>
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

// Sums φ(s)ψᵀ over the samples into M (row-major k × k), where ψ is what row_vector(s, idx, val)
// writes (returning its nonzero count), chunk by chunk as above.
template <class RowVector>
void accumulate_outer(const Problem& p, int max_nonzeros, int threads,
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
    std::vector<int> idx(kRun * width), count(kRun);
    std::vector<double> val(kRun * width);
    for (int c = t; c < kSampleChunks; c += used) {
      std::vector<double>& P = c == 0 ? M : partial[c];
      P.assign(kk, 0.0);
      const std::size_t s0 = n * c / kSampleChunks, s1 = n * (c + 1) / kSampleChunks;
      for (std::size_t r0 = s0; r0 < s1; r0 += kRun) {
        const std::size_t r1 = std::min(s1, r0 + kRun);
        for (std::size_t s = r0; s < r1; ++s)
          count[s - r0] =
              row_vector(s, idx.data() + (s - r0) * width, val.data() + (s - r0) * width);
        for (std::size_t s = r0; s < r1; ++s) {
          const int q1 = count[s - r0];
          const int* vi = idx.data() + (s - r0) * width;
          const double* vv = val.data() + (s - r0) * width;
          for (std::int64_t e = p.phi_offset[s]; e < p.phi_offset[s + 1]; ++e) {
            const double u = p.phi_value[e];
            double* row = P.data() + static_cast<std::size_t>(p.phi_index[e]) * k;
            for (int q = 0; q < q1; ++q) row[vi[q]] += u * vv[q];
          }
        }
      }
    }
  });
  for (int c = 1; c < kSampleChunks; ++c) {
    const double* P = partial[c].data();
    for (std::size_t e = 0; e < kk; ++e) M[e] += P[e];
  }
}

// The greedy action of w in every sample's next state (ties to the lowest action), or
// kAbsorbing. Only the action is kept: φ(s′, π(s′)) is recomputed where it is summed, since
// materialising it for all samples (144 MB at a million) cost more in page faults and memory
// traffic than the recomputation.
constexpr std::uint16_t kAbsorbing = 0xffff;
void greedy_actions(const Problem& p, const Eigen::VectorXd& w, int threads,
                    std::vector<std::uint16_t>& best) {
  const std::size_t n = p.size();
  best.resize(n);
  parallel(threads, [&](int t) {
    std::vector<int> idx(static_cast<std::size_t>(p.max_next_nonzeros));
    std::vector<double> val(idx.size());
    // Contiguous blocks: interleaved samples made the threads share cache lines of the outputs.
    const std::size_t s0 = n * t / threads, s1 = n * (t + 1) / threads;
    for (std::size_t s = s0; s < s1; ++s) {
      if (p.absorbing[s]) {
        best[s] = kAbsorbing;
        continue;
      }
      double best_q = -INFINITY;
      best[s] = 0;
      for (int a = 0; a < p.action_count; ++a) {
        const int c = p.next_features(p.next_state[s], a, idx.data(), val.data());
        double q = 0.0;
        for (int j = 0; j < c; ++j) q += w[idx[j]] * val[j];
        if (q > best_q) {  // strict: ties stay with the lowest action
          best_q = q;
          best[s] = static_cast<std::uint16_t>(a);
        }
      }
    }
  });
}

Status validate(const Problem& p) {
  if (p.feature_count <= 0 || p.action_count <= 0)
    return error_status("feature and action counts must be positive");
  const std::size_t n = p.size();
  if (p.phi_offset.size() != n + 1 || p.absorbing.size() != n || p.next_state.size() != n)
    return error_status("sample arrays have inconsistent lengths");
  if (n == 0) return error_status("no samples");
  for (int i : p.phi_index)
    if (i < 0 || i >= p.feature_count)
      return error_status("feature index " + std::to_string(i) + " out of range");
  if (!p.next_features || p.max_next_nonzeros <= 0)
    return error_status("next_features callback missing");
  return ok_status();
}

// The policy-independent part: C = ΦᵀΦ and b = Φᵀr.
struct Fixed {
  std::vector<double> C;
  Eigen::VectorXd b;
};

// Buffers reused across the iterations of one LSPI call (fresh large allocations cost page
// faults every iteration).
struct Workspace {
  std::vector<double> D;
  std::vector<std::uint16_t> best_action;
  std::vector<std::vector<double>> partial;
};

Fixed fixed_part(const Problem& p, int threads, Workspace& ws) {
  Fixed f;
  int widest = 1;
  for (std::size_t s = 0; s < p.size(); ++s)
    widest = std::max(widest, static_cast<int>(p.phi_offset[s + 1] - p.phi_offset[s]));
  accumulate_outer(p, widest, threads, ws.partial, f.C, [&](std::size_t s, int* idx, double* val) {
    const std::int64_t e0 = p.phi_offset[s], e1 = p.phi_offset[s + 1];
    std::copy(p.phi_index.begin() + e0, p.phi_index.begin() + e1, idx);
    std::copy(p.phi_value.begin() + e0, p.phi_value.begin() + e1, val);
    return static_cast<int>(e1 - e0);
  });
  f.b = Eigen::VectorXd::Zero(p.feature_count);
  for (std::size_t s = 0; s < p.size(); ++s)
    for (std::int64_t e = p.phi_offset[s]; e < p.phi_offset[s + 1]; ++e)
      f.b[p.phi_index[e]] += p.phi_value[e] * p.reward[s];
  return f;
}

Result<Solution> evaluate(const Problem& p, const Fixed& fixed, const Eigen::VectorXd& w,
                          const Options& o, const Prior* prior, Workspace& ws) {
  const int k = p.feature_count;
  std::vector<double>& D = ws.D;
  greedy_actions(p, w, o.threads, ws.best_action);
  accumulate_outer(p, p.max_next_nonzeros, o.threads, ws.partial, D,
                   [&](std::size_t s, int* idx, double* val) {
                     const std::uint16_t a = ws.best_action[s];
                     return a == kAbsorbing ? 0 : p.next_features(p.next_state[s], a, idx, val);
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
  if (Status v = validate(p); !v) return Result<Solution>::failure(v.error());
  if (w.size() != p.feature_count)
    return Result<Solution>::failure("policy weights have the wrong dimension");
  Options opt = o;
  opt.threads = std::max(1, o.threads);
  Workspace ws;
  const Fixed fixed = fixed_part(p, opt.threads, ws);
  auto s = evaluate(p, fixed, w, opt, prior, ws);
  if (s) s->iterations = 1;
  return s;
}

Result<Solution> lspi(const Problem& p, const Eigen::VectorXd& initial, const Options& o,
                      const Prior* prior) {
  if (Status v = validate(p); !v) return Result<Solution>::failure(v.error());
  if (initial.size() != p.feature_count)
    return Result<Solution>::failure("initial weights have the wrong dimension");
  Options opt = o;
  opt.threads = std::max(1, o.threads);
  Workspace ws;
  const Fixed fixed = fixed_part(p, opt.threads, ws);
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
