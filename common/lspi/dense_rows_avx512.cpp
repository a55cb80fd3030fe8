// dense_rows.hpp's kernel eight columns at a time, compiled with -mavx512f -ffp-contract=off
// (CMakeLists.txt) and called only where the CPU has AVX-512F (lspi.cpp checks).
#include "lspi/dense_rows_kernel.hpp"

namespace activesense::lspi::dense::avx512 {

void add_rows(double* P, int k, const int* phi_index, const double* phi_value, int count,
              DenseRow psi, bool upper_only) {
  add_rows_over<kWidth>(P, k, phi_index, phi_value, count, psi, upper_only);
}

}  // namespace activesense::lspi::dense::avx512
