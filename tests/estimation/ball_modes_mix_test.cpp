// The ball filter's three-mode kernels (estimation/ball_lanes.hpp) against a plain Eigen
// interacting multiple model, at both widths: the mixing's shares, means and covariances to 1e-12
// on random particles (edge shares 0, 1 and 1e-310, kick and stop probabilities 0 included), the
// at-rest mode's velocity and its covariance exactly 0 after mixing and after 2,000 corrections.
// The AVX-vs-SSE2 test (filter_test.cpp) cannot catch a mistake both widths share; this can.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "estimation/ball_lanes.hpp"

namespace activesense {
namespace {

using Eigen::Matrix4d;
using Eigen::Vector4d;

// One mode's particles in the kernels' layout (BallModeArrays' without the filter).
struct ModeData {
  std::vector<double> d;
  int n;
  explicit ModeData(int count) : d(20 * static_cast<std::size_t>(count)), n(count) {}
  lanes::ModeLanes lanes() { return {d.data(), n}; }
  Vector4d mean(int i) const {
    Vector4d m;
    for (int k = 0; k < 4; ++k) m(k) = d[k * n + i];
    return m;
  }
  Matrix4d cov(int i) const {
    Matrix4d P;
    for (int e = 0; e < 16; ++e) P(e % 4, e / 4) = d[(4 + e) * n + i];
    return P;
  }
  void set(int i, const Vector4d& m, const Matrix4d& P) {
    for (int k = 0; k < 4; ++k) d[k * n + i] = m(k);
    for (int e = 0; e < 16; ++e) d[(4 + e) * n + i] = P(e % 4, e / 4);
  }
};

Matrix4d random_spd(std::mt19937_64& g, double scale) {
  std::normal_distribution<double> normal;
  Matrix4d a;
  for (int e = 0; e < 16; ++e) a(e % 4, e / 4) = normal(g);
  return scale * (a * a.transpose() + 0.1 * Matrix4d::Identity());
}

Matrix4d column_major(const double* e16) {
  Matrix4d m;
  for (int e = 0; e < 16; ++e) m(e % 4, e / 4) = e16[e];
  return m;
}

struct Mixed {
  Vector4d m[3];
  Matrix4d P[3];
  double share[3];
};

// The textbook IMM restart: c_j = Σ_i Π_ij μ_i, w_ij = Π_ij μ_i / c_j, m_j = Σ w_ij m_i,
// P_j = Σ w_ij (P_i + E_ij + (m_i − m_j)(m_i − m_j)ᵀ), modes 0 at rest, 1 rolling, 2 kicked; at
// rest is the projection onto v = 0 (the position block of its moment match); E the entry
// impulses (a push into rolling from rest, a kick into kicked from rest or rolling).
Mixed textbook_imm(const Vector4d m[3], const Matrix4d P[3], double mu_rest, double mu_kicked,
                   const lanes::ModeTransitions& t) {
  const double mu[3] = {mu_rest, std::max(0.0, 1.0 - mu_rest - mu_kicked), mu_kicked};
  const double u = 1.0 - t.p_kick;
  Eigen::Matrix3d pi;
  pi << u * (1 - t.p_push), u * t.p_push, t.p_kick,  //
      u * t.p_stop, u * (1 - t.p_stop), t.p_kick,    //
      0.0, t.p_exit, 1 - t.p_exit;
  Matrix4d entry[3][3];
  for (auto& row : entry)
    for (auto& e : row) e.setZero();
  entry[0][1] = column_major(t.push_impulse);
  entry[0][2] = entry[1][2] = column_major(t.kick_impulse);
  Mixed out;
  for (int j = 0; j < 3; ++j) {
    double c = 0;
    for (int i = 0; i < 3; ++i) c += pi(i, j) * mu[i];
    out.share[j] = c;
    if (!(c > 1e-300)) {  // no share to restart: left as it was
      out.m[j] = m[j];
      out.P[j] = P[j];
      continue;
    }
    Vector4d mj = Vector4d::Zero();
    for (int i = 0; i < 3; ++i) mj += (pi(i, j) * mu[i] / c) * m[i];
    if (j == 0) mj(2) = mj(3) = 0.0;
    Matrix4d pj = Matrix4d::Zero();
    for (int i = 0; i < 3; ++i) {
      const Vector4d d = m[i] - mj;
      pj += (pi(i, j) * mu[i] / c) * (P[i] + entry[i][j] + d * d.transpose());
    }
    if (j == 0) {
      const Eigen::Matrix2d position = pj.topLeftCorner<2, 2>();
      pj.setZero();
      pj.topLeftCorner<2, 2>() = position;
    }
    out.m[j] = mj;
    out.P[j] = pj;
  }
  return out;
}

void fill_impulse(double v, double dt, double* out) {
  out[0] = out[5] = v * dt * dt / 3.0;
  out[8] = out[2] = out[13] = out[7] = v * dt / 2.0;
  out[10] = out[15] = v;
}

bool rest_velocity_is_zero(const ModeData& rest, int i) {
  const Vector4d m = rest.mean(i);
  const Matrix4d q = rest.cov(i);
  for (int e = 0; e < 16; ++e)
    if (!(e % 4 < 2 && e / 4 < 2) && q(e % 4, e / 4) != 0.0) return false;
  return m(2) == 0.0 && m(3) == 0.0;
}

void expect_the_textbook_mixing(bool avx) {
  std::mt19937_64 g(12345);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::normal_distribution<double> normal;
  int particles = 0;
  for (int rep = 0; rep < 400; ++rep) {
    const int n = 1 + rep % 11;  // every tail of the vector widths
    ModeData rest(n), rolling(n), kicked(n);
    std::vector<double> rest_prob(n), kick_prob(n);
    lanes::ModeTransitions t{};
    t.p_kick = rep % 5 == 0 ? 0.0 : uniform(g) * 0.5;
    t.p_push = 0.001 + uniform(g) * 0.5;
    t.p_stop = rep % 7 == 0 ? 0.0 : uniform(g) * 0.5;
    t.p_exit = 0.001 + uniform(g) * 0.5;
    const double dt = 1.0 / 30 * (1 + rep % 4);
    fill_impulse(100 + 20000 * uniform(g), dt, t.kick_impulse);
    fill_impulse(1 + 2500 * uniform(g), dt, t.push_impulse);
    std::vector<Vector4d> m0[3];
    std::vector<Matrix4d> p0[3];
    for (int i = 0; i < n; ++i) {
      const Vector4d ms(100 * normal(g), 100 * normal(g), 0.0, 0.0);
      const Vector4d mr(100 * normal(g), 100 * normal(g), 50 * normal(g), 50 * normal(g));
      const Vector4d mk(100 * normal(g), 100 * normal(g), 200 * normal(g), 200 * normal(g));
      Matrix4d ps = Matrix4d::Zero();
      ps.topLeftCorner<2, 2>() = random_spd(g, 10).topLeftCorner<2, 2>();
      const Matrix4d pr = random_spd(g, 20), pk = random_spd(g, 500);
      rest.set(i, ms, ps);
      rolling.set(i, mr, pr);
      kicked.set(i, mk, pk);
      m0[0].push_back(ms);
      m0[1].push_back(mr);
      m0[2].push_back(mk);
      p0[0].push_back(ps);
      p0[1].push_back(pr);
      p0[2].push_back(pk);
      double a = uniform(g), b = uniform(g);
      switch ((rep + i) % 6) {
        case 0:
          a = 0;
          break;
        case 1:
          b = 0;
          break;
        case 2:
          a = 1, b = 0;
          break;
        case 3:
          a = 0, b = 1;
          break;
        case 4:
          break;
        default:
          a = b = 1e-310;
          break;  // rolling all but alone
      }
      if (a + b > 1) a = 1 - a, b = 1 - b;
      rest_prob[i] = a;
      kick_prob[i] = b;
    }
    const std::vector<double> rest_prob0 = rest_prob, kick_prob0 = kick_prob;
    lanes::mix_modes(avx, rest.lanes(), rolling.lanes(), kicked.lanes(), rest_prob.data(),
                     kick_prob.data(), t);
    for (int i = 0; i < n; ++i, ++particles) {
      const Vector4d m[3] = {m0[0][i], m0[1][i], m0[2][i]};
      const Matrix4d P[3] = {p0[0][i], p0[1][i], p0[2][i]};
      const Mixed want = textbook_imm(m, P, rest_prob0[i], kick_prob0[i], t);
      const ModeData* got[3] = {&rest, &rolling, &kicked};
      for (int j = 0; j < 3; ++j) {
        const double mean_error = (got[j]->mean(i) - want.m[j]).cwiseAbs().maxCoeff() /
                                  std::max(1.0, want.m[j].cwiseAbs().maxCoeff());
        const double cov_error = (got[j]->cov(i) - want.P[j]).cwiseAbs().maxCoeff() /
                                 std::max(1.0, want.P[j].cwiseAbs().maxCoeff());
        ASSERT_LE(mean_error, 1e-12) << "rep " << rep << ", particle " << i << ", mode " << j;
        ASSERT_LE(cov_error, 1e-12) << "rep " << rep << ", particle " << i << ", mode " << j;
      }
      ASSERT_NEAR(rest_prob[i], want.share[0], 1e-15);
      ASSERT_NEAR(kick_prob[i], want.share[2], 1e-15);
      ASSERT_NEAR(rest_prob[i] + kick_prob[i] + want.share[1], 1.0, 1e-14);
      ASSERT_TRUE(rest_velocity_is_zero(rest, i)) << "rep " << rep << ", particle " << i;
    }
  }
  EXPECT_EQ(particles, 2386);
}

TEST(BallModesMix, TwoAtATimeIsTheTextbookImm) { expect_the_textbook_mixing(false); }

TEST(BallModesMix, FourAtATimeIsTheTextbookImm) {
  if (!lanes::avx_available()) GTEST_SKIP() << "no AVX lanes here (build or CPU)";
  expect_the_textbook_mixing(true);
}

// The at-rest mode through innovate + correct, both widths: its velocity and every covariance
// entry outside the position block stay exactly 0, the position variance finite and positive.
TEST(BallModesMix, TheAtRestModeKeepsZeroVelocityThroughCorrections) {
  for (const bool avx : {false, true}) {
    if (avx && !lanes::avx_available()) continue;
    std::mt19937_64 g(99);
    std::normal_distribution<double> normal;
    std::uniform_real_distribution<double> uniform(0.0, 1.0);
    const int n = 13;
    ModeData rest(n);
    std::vector<double> px(n), py(n), c(n), s(n);
    for (int i = 0; i < n; ++i) {
      Matrix4d P = Matrix4d::Zero();
      P.topLeftCorner<2, 2>() = random_spd(g, 30).topLeftCorner<2, 2>();
      rest.set(i, Vector4d(100 * normal(g), 100 * normal(g), 0.0, 0.0), P);
      px[i] = 100 * normal(g);
      py[i] = 100 * normal(g);
      const double th = 6.28 * uniform(g);
      c[i] = std::cos(th);
      s[i] = std::sin(th);
    }
    std::vector<double> buf(8 * n);
    const lanes::InnovationLanes in{&buf[0],     &buf[n],     &buf[2 * n], &buf[3 * n],
                                    &buf[4 * n], &buf[5 * n], &buf[6 * n], &buf[7 * n]};
    const lanes::PoseLanes pose{px.data(), py.data(), c.data(), s.data()};
    for (int k = 0; k < 2000; ++k) {
      const double bearing = 2 * uniform(g) - 1;
      const lanes::Detected z{5 + 300 * uniform(g), std::cos(bearing), std::sin(bearing),
                              1 + 50 * uniform(g), 0.01 + 50 * uniform(g)};
      lanes::innovate_mode(avx, rest.lanes(), pose, z, in);
      lanes::correct_mode(avx, rest.lanes(), in);
      for (int i = 0; i < n; ++i) {
        ASSERT_TRUE(rest_velocity_is_zero(rest, i)) << "correction " << k << ", particle " << i;
        const double p00 = rest.cov(i)(0, 0);
        ASSERT_TRUE(std::isfinite(p00) && p00 > 0.0) << p00;
      }
    }
  }
}

}  // namespace
}  // namespace activesense
