// Small-matrix GEMM for the nn hot path: C (M x N, row-major, ldc) = or += A' B (+ bias, ReLU),
// where B is row-major K x N (ldb) and A'(i, p) = A[i * sai + p * sap], so A' may be a matrix
// or the transpose of one without copying. float runs a register-blocked broadcast kernel with
// no packing (the right trade at widths 16-128 and hundreds of rows), dispatched at run time to
// the best SIMD target with the same bits on every target (gemm_kernels.cc); double (tests and
// gradient checks) uses Eigen. Single-threaded, allocation-free.
#pragma once

#include <cstddef>

namespace mf::nn {

struct GemmEpilogue {
  const void* bias =
      nullptr;        // N values of the matrix type, added per column (only if !accumulate)
  bool relu = false;  // max(0, .) after the bias (only if !accumulate)
};

template <class T>
void gemm(int M, int N, int K, const T* A, std::ptrdiff_t sai, std::ptrdiff_t sap, const T* B,
          std::ptrdiff_t ldb, T* C, std::ptrdiff_t ldc, bool accumulate, GemmEpilogue ep = {});

}  // namespace mf::nn
