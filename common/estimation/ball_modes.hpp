// One ball mode's Kalman filters over all particles, as a structure of arrays: component k of
// particle i's mean at mean(k)[i], element (r, c) of its covariance at cov(r + 4 c)[i] (Eigen's
// column-major order), so that the filter's per-particle algebra runs over several particles per
// vector instruction, each particle's arithmetic unchanged (ball_lanes.hpp). Also the ball gate's
// rule over one particle's modes.
#pragma once

#include <Eigen/Dense>
#include <algorithm>
#include <limits>
#include <vector>

#include "estimation/ball_lanes.hpp"

namespace activesense {

class BallModeArrays {
 public:
  static constexpr int kComponents = 4 + 16;

  void assign(int n, const Eigen::Vector4d& m, const Eigen::Matrix4d& P) {
    n_ = n;
    data_.resize(static_cast<std::size_t>(kComponents) * n);
    for (int i = 0; i < n; ++i) set(i, m, P);
  }
  int size() const { return n_; }
  lanes::ModeLanes lanes() { return {data_.data(), n_}; }

  double* mean(int k) { return data_.data() + static_cast<std::size_t>(k) * n_; }
  const double* mean(int k) const { return data_.data() + static_cast<std::size_t>(k) * n_; }
  double* cov(int e) { return mean(4 + e); }
  const double* cov(int e) const { return mean(4 + e); }

  Eigen::Vector4d mean_of(int i) const { return {mean(0)[i], mean(1)[i], mean(2)[i], mean(3)[i]}; }
  Eigen::Matrix4d cov_of(int i) const {
    Eigen::Matrix4d P;
    for (int e = 0; e < 16; ++e) P.data()[e] = cov(e)[i];
    return P;
  }
  // The top-left 2x2 block: the position's covariance.
  Eigen::Matrix2d position_cov_of(int i) const {
    Eigen::Matrix2d P;
    P << cov(0)[i], cov(4)[i], cov(1)[i], cov(5)[i];
    return P;
  }
  void set_mean(int i, const Eigen::Vector4d& m) {
    for (int k = 0; k < 4; ++k) mean(k)[i] = m(k);
  }
  void set_cov(int i, const Eigen::Matrix4d& P) {
    for (int e = 0; e < 16; ++e) cov(e)[i] = P.data()[e];
  }
  void set(int i, const Eigen::Vector4d& m, const Eigen::Matrix4d& P) {
    set_mean(i, m);
    set_cov(i, P);
  }
  // Every particle's mean from `other` (the covariances stay).
  void copy_means_from(const BallModeArrays& other) {
    std::copy(other.data_.begin(), other.data_.begin() + 4 * static_cast<std::size_t>(n_),
              data_.begin());
  }

  // Particle i becomes the former particle idx[i]; `scratch` trades places with the storage, so
  // no heap allocation once it has its size.
  void gather(const std::vector<int>& idx, std::vector<double>& scratch) {
    scratch.resize(data_.size());
    for (int k = 0; k < kComponents; ++k) {
      const double* from = mean(k);
      double* to = scratch.data() + static_cast<std::size_t>(k) * n_;
      for (int i = 0; i < n_; ++i) to[i] = from[idx[i]];
    }
    data_.swap(scratch);
  }

 private:
  int n_ = 0;
  std::vector<double> data_;
};

// The ball gate counts a mode from this share of its particle up (gated_d2).
constexpr double kGateMinModeShare = 1e-3;

// One value per ball-motion mode of a particle; named, so that a call cannot swap two modes.
struct PerBallMode {
  double rolling = 0.0;
  double kicked = 0.0;
  double at_rest = 0.0;
};

// The squared Mahalanobis distance of a ball detection that the gate reads for one particle with
// the three modes: the nearest of the modes the particle believes in (a share of at least
// kGateMinModeShare). A detection any such mode explains is not an outlier; a mode with a
// negligible share is left out, since it keeps growing its covariance unchecked (no kick expected,
// or every detection went against it) and would widen the gate for every outlier. The shares sum
// to 1, so in the filter at least one mode counts; none gives infinity.
inline double gated_d2(const PerBallMode& share, const PerBallMode& d2) {
  double nearest = std::numeric_limits<double>::infinity();
  if (share.rolling >= kGateMinModeShare) nearest = d2.rolling;
  if (share.kicked >= kGateMinModeShare) nearest = std::min(nearest, d2.kicked);
  if (share.at_rest >= kGateMinModeShare) nearest = std::min(nearest, d2.at_rest);
  return nearest;
}

}  // namespace activesense
