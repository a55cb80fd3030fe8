// The one body of dense_rows.hpp's kernels, included by each width's translation unit only (in an
// unnamed namespace, so no instruction set's code is shared with another's). Separate multiply
// and add, compiled with -ffp-contract=off: a fused multiply-add would round once, not twice.
#pragma once

#include <cstddef>
#include <cstring>

#include "lspi/dense_rows.hpp"

namespace activesense::lspi::dense {
namespace {

template <int W>
void add_rows_over(double* P, int k, const int* phi_index, const double* phi_value, int count,
                   DenseRow psi, bool upper_only) {
  using V [[gnu::vector_size(W * sizeof(double))]] = double;
  for (int e = 0; e < count; ++e) {
    const int r = phi_index[e];
    double* row = P + static_cast<std::size_t>(r) * k + psi.lo;
    const double u = phi_value[e];
    for (int q = upper_only ? (r - psi.lo) / W * W : 0; q < psi.width; q += W) {
      V x, d;
      std::memcpy(&x, row + q, sizeof x);
      std::memcpy(&d, psi.value + q, sizeof d);
      const V product = u * d;
      x += product;
      std::memcpy(row + q, &x, sizeof x);
    }
  }
}

}  // namespace
}  // namespace activesense::lspi::dense
