// LSTDQ's sums over a sample whose row vector ψ spans few columns: ψ laid out densely over a run
// of columns (zeros between its entries) and added into each of φ's rows a vector at a time.
// Adding u·0 leaves an entry's bits as they are (a sum that starts at +0 never becomes −0, and
// the caller passes finite values only), and every entry still receives its products in φ's
// order, so the bits are those of the sparse loop in lspi.cpp. One kernel per vector width, each
// in a translation unit compiled for its instruction set (CMakeLists.txt); plain pointers only.
#pragma once

namespace activesense::lspi::dense {

// ψ densely over columns [lo, lo + width) of a row-major k-column matrix; width is a multiple of
// the kernel's vector width and lo + width <= k.
struct DenseRow {
  const double* value;
  int lo, width;
};

// For each entry e of φ (count of them): row phi_index[e] of P, columns [lo, lo + width), gets
// phi_value[e] · ψ. upper_only: from the vector holding column phi_index[e] on (ψ is φ itself;
// what lands left of the diagonal is overwritten when the caller mirrors the triangle).
using AddRows = void (*)(double* P, int k, const int* phi_index, const double* phi_value,
                         int count, DenseRow psi, bool upper_only);

namespace avx2 {
inline constexpr int kWidth = 4;
void add_rows(double* P, int k, const int* phi_index, const double* phi_value, int count,
              DenseRow psi, bool upper_only);
}  // namespace avx2
namespace avx512 {
inline constexpr int kWidth = 8;
void add_rows(double* P, int k, const int* phi_index, const double* phi_value, int count,
              DenseRow psi, bool upper_only);
}  // namespace avx512

}  // namespace activesense::lspi::dense
