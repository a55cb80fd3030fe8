// The solver: the hand cases, the chain walks of Lagoudakis & Parr (checked against value
// iteration on the known model), thread-count independence and the 200,000-sample synthetic set.
#include "lspi/lspi.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "random/rng.hpp"
#include "support/lstdq_synthetic.hpp"

namespace activesense::lspi {
namespace {

// One-hot basis over (state, action): feature s * actions + a.
Problem one_hot_problem(int states, int actions) {
  Problem p;
  p.feature_count = states * actions;
  p.action_count = actions;
  p.max_next_nonzeros = 1;
  p.next_features = [actions](std::int64_t s, int a, int* idx, double* val) {
    idx[0] = static_cast<int>(s) * actions + a;
    val[0] = 1.0;
    return 1;
  };
  return p;
}

void add_one_hot(Problem& p, int s, int a, double r, bool absorbing, int next) {
  const int idx = s * p.action_count + a;
  const double one = 1.0;
  p.add(&idx, &one, 1, r, absorbing, next);
}

TEST(Lstdq, HandCases) {
  Options o;
  o.gamma = 0.9;
  const Eigen::VectorXd w0 = Eigen::VectorXd::Zero(2);
  {
    Problem p = one_hot_problem(2, 1);
    add_one_hot(p, 0, 0, 1.0, false, 0);
    add_one_hot(p, 1, 0, -1.0, false, 1);
    auto s = lstdq(p, w0, o);
    ASSERT_TRUE(s) << s.error();
    EXPECT_NEAR(s->weights[0], 10.0, 1e-12);
    EXPECT_NEAR(s->weights[1], -10.0, 1e-12);
  }
  {
    Problem p = one_hot_problem(2, 1);
    add_one_hot(p, 0, 0, 1.0, false, 0);
    Options ridge = o;
    ridge.ridge = 0.1;
    auto s = lstdq(p, w0, ridge);
    ASSERT_TRUE(s) << s.error();
    EXPECT_NEAR(s->weights[0], 5.0, 1e-12);
    EXPECT_NEAR(s->weights[1], 0.0, 1e-12);
    auto singular = lstdq(p, w0, o);
    ASSERT_FALSE(singular);
    EXPECT_NE(singular.error().find("singular"), std::string::npos) << singular.error();
  }
  {
    Problem p = one_hot_problem(2, 1);
    add_one_hot(p, 0, 0, 1.0, true, 0);
    add_one_hot(p, 1, 0, -1.0, false, 1);
    auto s = lstdq(p, w0, o);
    ASSERT_TRUE(s) << s.error();
    EXPECT_NEAR(s->weights[0], 1.0, 1e-12);
    EXPECT_NEAR(s->weights[1], -10.0, 1e-12);
  }
}

TEST(Lstdq, RejectsMalformedProblems) {
  Problem p = one_hot_problem(2, 1);
  EXPECT_FALSE(lstdq(p, Eigen::VectorXd::Zero(2), Options{}));  // no samples
  const int bad = 7;
  const double one = 1.0;
  p.add(&bad, &one, 1, 0.0, false, 0);
  EXPECT_FALSE(lstdq(p, Eigen::VectorXd::Zero(2), Options{}));
}

// Offsets a caller filled in by hand, not through add(): each inconsistency is an error with
// its reason, never a read past the arrays; a negative index among valid ones is found too.
TEST(Lstdq, RejectsInconsistentFeatureOffsets) {
  const auto base = [] {
    Problem p = one_hot_problem(2, 1);
    add_one_hot(p, 0, 0, 1.0, false, 1);
    add_one_hot(p, 1, 0, 0.0, false, 0);
    return p;
  };
  ASSERT_TRUE(lstdq(base(), Eigen::VectorXd::Zero(2), Options{}));
  const auto error_of = [](const Problem& p) {
    auto s = lstdq(p, Eigen::VectorXd::Zero(2), Options{});
    return s ? std::string("accepted") : s.error();
  };
  Problem past_end = base();
  past_end.phi_offset.back() = 1000;  // would read 998 entries past the arrays
  EXPECT_NE(error_of(past_end).find("offsets do not match"), std::string::npos);
  Problem not_from_zero = base();
  not_from_zero.phi_offset[0] = 1;
  EXPECT_NE(error_of(not_from_zero).find("offsets do not match"), std::string::npos);
  Problem decreasing = base();
  decreasing.phi_offset[1] = 3;  // {0, 3, 2}: sample 1 would end before it starts
  EXPECT_NE(error_of(decreasing).find("offsets decrease at sample 1"), std::string::npos)
      << error_of(decreasing);
  Problem values_short = base();
  values_short.phi_value.pop_back();
  EXPECT_NE(error_of(values_short).find("offsets do not match"), std::string::npos);
  Problem negative = base();
  negative.phi_index[1] = -3;
  EXPECT_NE(error_of(negative).find("feature index -3 out of range"), std::string::npos);
}

// The chain walk: actions L (0) and R (1) move one state with probability 0.9, the other way
// otherwise; the ends bounce. Reward 1 on entering a rewarded state.
struct Chain {
  int n;
  std::vector<int> rewarded;  // 0-based
  double reward(int s) const {
    for (int r : rewarded)
      if (r == s) return 1.0;
    return 0.0;
  }
  int move(int s, int dir) const { return std::clamp(s + dir, 0, n - 1); }
};

std::vector<int> optimal_policy(const Chain& c, double gamma) {
  std::vector<double> v(c.n, 0.0);
  std::vector<int> pi(c.n, 0);
  for (int it = 0; it < 2000; ++it) {
    std::vector<double> nv(c.n);
    for (int s = 0; s < c.n; ++s) {
      double best = -1e9;
      for (int a = 0; a < 2; ++a) {
        const int dir = a == 0 ? -1 : 1;
        const int ok = c.move(s, dir), slip = c.move(s, -dir);
        const double q =
            0.9 * (c.reward(ok) + gamma * v[ok]) + 0.1 * (c.reward(slip) + gamma * v[slip]);
        if (q > best + 1e-15) best = q, pi[s] = a;
      }
      nv[s] = best;
    }
    v = nv;
  }
  return pi;
}

std::vector<int> lspi_policy(const Chain& c, int samples, std::uint64_t seed, int threads = 1) {
  Problem p = one_hot_problem(c.n, 2);
  Rng rng(seed);
  for (int k = 0; k < samples; ++k) {
    const int s = static_cast<int>(rng.below(c.n)), a = static_cast<int>(rng.below(2));
    const int dir = a == 0 ? -1 : 1;
    const int next = c.move(s, rng.bernoulli(0.9) ? dir : -dir);
    add_one_hot(p, s, a, c.reward(next), false, next);
  }
  Options o;
  o.gamma = 0.9;
  o.tolerance = 1e-9;
  o.max_iterations = 50;
  o.threads = threads;
  auto sol = lspi(p, Eigen::VectorXd::Zero(p.feature_count), o);
  EXPECT_TRUE(sol) << sol.error();
  EXPECT_TRUE(sol->converged);
  std::vector<int> pi(c.n);
  for (int s = 0; s < c.n; ++s) pi[s] = sol->weights[2 * s + 1] > sol->weights[2 * s] ? 1 : 0;
  return pi;
}

TEST(Lspi, FourStateChainEndsAtRRLL) {
  const Chain c{4, {1, 2}};
  const auto opt = optimal_policy(c, 0.9);
  EXPECT_EQ(opt, (std::vector<int>{1, 1, 0, 0}));
  EXPECT_EQ(lspi_policy(c, 2000, 1), opt);
}

TEST(Lspi, TwentyStateChainEndsAtLeftHalfLRightHalfR) {
  const Chain c{20, {0, 19}};
  const auto opt = optimal_policy(c, 0.9);
  for (int s = 0; s < 20; ++s) EXPECT_EQ(opt[s], s < 10 ? 0 : 1) << s;
  EXPECT_EQ(lspi_policy(c, 20000, 2), opt);
}

TEST(Lspi, ResultsDoNotDependOnTheThreadCount) {
  const Chain c{20, {0, 19}};
  Problem p = one_hot_problem(c.n, 2);
  Rng rng(5);
  for (int k = 0; k < 5000; ++k) {
    const int s = static_cast<int>(rng.below(c.n)), a = static_cast<int>(rng.below(2));
    const int next = c.move(s, a == 0 ? -1 : 1);
    add_one_hot(p, s, a, c.reward(next), false, next);
  }
  Options o;
  o.ridge = 1e-6;
  auto one = lspi(p, Eigen::VectorXd::Zero(p.feature_count), o);
  o.threads = 3;
  auto three = lspi(p, Eigen::VectorXd::Zero(p.feature_count), o);
  ASSERT_TRUE(one && three);
  EXPECT_EQ(
      std::memcmp(one->weights.data(), three->weights.data(), sizeof(double) * p.feature_count), 0);
  EXPECT_EQ(one->iterations, three->iterations);
}

// How a table problem names its next states: by table entry (shared by the samples that reach
// it), one id per sample, or by table entry spread far apart (too wide for a direct table).
enum class NextIds { kShared, kPerSample, kSpread };
constexpr int kSpreadShift = 50;

// A random problem over a table of states with kNonzeros (3 unless given) nonzero features per
// (state, action); `reversed` stores each φ(s, a) in descending feature order.
Problem table_problem(NextIds ids, bool reversed, int nonzeros = 3) {
  constexpr int kStates = 40, kBlock = 6, kActions = 3;
  Rng rng(11);
  auto table = std::make_shared<std::vector<std::pair<int, double>>>();
  for (int st = 0; st < kStates; ++st) {
    const int first = static_cast<int>(rng.below(kBlock - nonzeros + 1));
    for (int j = 0; j < nonzeros; ++j) table->push_back({first + j, 0.5 + rng.uniform()});
  }
  auto next_of = std::make_shared<std::vector<int>>();
  Problem p;
  p.feature_count = kBlock * kActions;
  p.action_count = kActions;
  p.max_next_nonzeros = nonzeros;
  p.next_features = [table, next_of, ids, nonzeros](std::int64_t id, int a, int* idx, double* val) {
    const int st = ids == NextIds::kPerSample ? (*next_of)[static_cast<std::size_t>(id)]
                   : ids == NextIds::kSpread  ? static_cast<int>(id >> kSpreadShift)
                                              : static_cast<int>(id);
    for (int j = 0; j < nonzeros; ++j) {
      idx[j] = (*table)[st * nonzeros + j].first + kBlock * a;
      val[j] = (*table)[st * nonzeros + j].second;
    }
    return nonzeros;
  };
  for (int t = 0; t < 3000; ++t) {
    const int st = static_cast<int>(rng.below(kStates)), a = static_cast<int>(rng.below(kActions));
    const int next = static_cast<int>(rng.below(kStates));
    const double r = rng.uniform() - 0.3;
    int idx[kBlock];
    double val[kBlock];
    for (int j = 0; j < nonzeros; ++j) {
      const int from = reversed ? nonzeros - 1 - j : j;
      idx[j] = (*table)[st * nonzeros + from].first + kBlock * a;
      val[j] = (*table)[st * nonzeros + from].second;
    }
    next_of->push_back(next);
    const std::int64_t id = ids == NextIds::kPerSample ? t
                            : ids == NextIds::kSpread  ? std::int64_t{next} << kSpreadShift
                                                       : next;
    p.add(idx, val, nonzeros, r, t % 97 == 96, id);
  }
  return p;
}

TEST(Lspi, SharedNextStatesAndFeatureOrderLeaveTheAnswer) {
  Options o;
  o.ridge = 1e-3;
  const Eigen::VectorXd w0 = Eigen::VectorXd::Zero(18);
  auto shared = lspi(table_problem(NextIds::kShared, false), w0, o);
  auto unique = lspi(table_problem(NextIds::kPerSample, false), w0, o);
  auto spread = lspi(table_problem(NextIds::kSpread, false), w0, o);
  auto reversed = lspi(table_problem(NextIds::kShared, true), w0, o);
  ASSERT_TRUE(shared && unique && spread && reversed);
  ASSERT_GT(shared->iterations, 1);
  // Greedy actions computed once per shared next state: the same bits as once per sample, or
  // as with ids too far apart to be merged.
  for (const auto* other : {&unique.value(), &spread.value()}) {
    EXPECT_EQ(std::memcmp(shared->weights.data(), other->weights.data(), sizeof(double) * 18), 0);
    EXPECT_EQ(shared->iterations, other->iterations);
  }
  // Only ascending φ takes the triangular ΦᵀΦ; any order gives the same A up to rounding, and
  // A's policy-independent part is symmetric either way.
  EXPECT_LT((shared->A - reversed->A).norm(), 1e-12 * shared->A.norm());
  EXPECT_LT((shared->weights - reversed->weights).norm(), 1e-9 * shared->weights.norm());
}

// Five nonzeros: the sums take four rows of φ at a time (and the fifth alone), reading the kept
// rows of shared next states or recomputed ones; every path gives the same bits.
TEST(Lspi, FourRowsAtATimeAndKeptNextRowsLeaveTheBits) {
  Options o;
  o.ridge = 1e-3;
  const Eigen::VectorXd w0 = Eigen::VectorXd::Zero(18);
  auto shared = lspi(table_problem(NextIds::kShared, false, 5), w0, o);
  auto unique = lspi(table_problem(NextIds::kPerSample, false, 5), w0, o);
  auto spread = lspi(table_problem(NextIds::kSpread, false, 5), w0, o);
  o.threads = 2;
  auto two = lspi(table_problem(NextIds::kShared, false, 5), w0, o);
  ASSERT_TRUE(shared && unique && spread && two);
  ASSERT_GT(shared->iterations, 1);
  for (const auto* other : {&unique.value(), &spread.value(), &two.value()}) {
    EXPECT_EQ(std::memcmp(shared->weights.data(), other->weights.data(), sizeof(double) * 18), 0);
    EXPECT_EQ(std::memcmp(shared->A.data(), other->A.data(), sizeof(double) * 18 * 18), 0);
    EXPECT_EQ(shared->iterations, other->iterations);
  }
  // Against the plain definition, summed sample by sample: A = Σ φ (φ − γ φ′)ᵀ (the returned A
  // holds no ridge; it is added for the solve only).
  const Problem p = table_problem(NextIds::kShared, false, 5);
  Options plain;
  plain.ridge = o.ridge;
  auto one = lstdq(p, shared->weights, plain);
  ASSERT_TRUE(one);
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(18, 18);
  int idx[6];
  double val[6];
  for (std::size_t s = 0; s < p.size(); ++s) {
    Eigen::VectorXd phi = Eigen::VectorXd::Zero(18), next = Eigen::VectorXd::Zero(18);
    for (auto e = p.phi_offset[s]; e < p.phi_offset[s + 1]; ++e)
      phi[p.phi_index[e]] = p.phi_value[e];
    if (!p.absorbing[s]) {
      int best = 0;
      double best_q = -INFINITY;
      for (int a = 0; a < p.action_count; ++a) {
        const int c = p.next_features(p.next_state[s], a, idx, val);
        double q = 0;
        for (int i = 0; i < c; ++i) q += shared->weights[idx[i]] * val[i];
        if (q > best_q) best_q = q, best = a;
      }
      const int c = p.next_features(p.next_state[s], best, idx, val);
      for (int i = 0; i < c; ++i) next[idx[i]] = val[i];
    }
    A += phi * (phi - plain.gamma * next).transpose();
  }
  EXPECT_LT((one->A - A).norm(), 1e-12 * A.norm());
}

// b = Σ φ(s) r(s) is summed inside the pass over ΦᵀΦ (on one thread all of it, else the first
// chunk, the rest after): bit for bit the sum in sample order, for any thread count and for φ
// in either feature order.
TEST(Lstdq, BIsTheSumInSampleOrderForAnyThreadCount) {
  for (const bool reversed : {false, true}) {
    const Problem p = table_problem(NextIds::kShared, reversed, 5);
    Eigen::VectorXd b = Eigen::VectorXd::Zero(p.feature_count);
    for (std::size_t s = 0; s < p.size(); ++s)
      for (auto e = p.phi_offset[s]; e < p.phi_offset[s + 1]; ++e)
        b[p.phi_index[e]] += p.phi_value[e] * p.reward[s];
    for (const int threads : {1, 2, 3}) {
      Options o;
      o.ridge = 1e-3;
      o.threads = threads;
      auto one = lstdq(p, Eigen::VectorXd::Zero(p.feature_count), o);
      ASSERT_TRUE(one) << one.error();
      EXPECT_EQ(std::memcmp(one->b.data(), b.data(), sizeof(double) * p.feature_count), 0)
          << "threads " << threads << ", reversed " << reversed;
    }
  }
}

TEST(Lspi, WarmStartFromAPriorAandB) {
  Problem p = one_hot_problem(2, 1);
  add_one_hot(p, 0, 0, 1.0, false, 0);
  // Alone the sample leaves A singular; a prior carrying the second sample's A and b fixes it.
  Prior prior{Eigen::MatrixXd::Zero(2, 2), Eigen::VectorXd::Zero(2)};
  prior.A(1, 1) = 0.1;
  prior.b[1] = -1.0;
  auto s = lspi(p, Eigen::VectorXd::Zero(2), Options{}, &prior);
  ASSERT_TRUE(s) << s.error();
  EXPECT_NEAR(s->weights[0], 10.0, 1e-12);
  EXPECT_NEAR(s->weights[1], -10.0, 1e-12);
}

TEST(Lstdq, SyntheticSetReproducesTheReferenceWeights) {
  auto data = testing_support::load_synthetic_lstdq(std::string(ACTIVESENSE_TEST_DATA_DIR) +
                                                    "/lstdq-synthetic");
  ASSERT_TRUE(data) << data.error();
  ASSERT_EQ(data->problem.size(), 200000u);
  Options o;
  o.gamma = 0.9;
  o.threads = 2;
  auto s = lstdq(data->problem, data->policy_weights, o);
  ASSERT_TRUE(s) << s.error();
  const double rel = (s->weights - data->reference_weights).norm() / data->reference_weights.norm();
  EXPECT_LT(rel, 1e-9) << "relative error " << rel;
  EXPECT_NEAR(s->weights.norm(), 0.242754483732240, 1e-9);
}

}  // namespace
}  // namespace activesense::lspi
