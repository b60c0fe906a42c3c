#include "operators/nn/gemm.h"

#include <Eigen/Core>
#include <algorithm>
#include <cstring>
#include <type_traits>

#if defined(__AVX512F__)
#include <immintrin.h>
#endif

namespace mf::nn {

namespace {

template <class T, class MapA>
void gemm_eigen_with(const MapA& a, int M, int N, int K, const T* B, std::ptrdiff_t ldb, T* C,
                     std::ptrdiff_t ldc, bool accumulate, GemmEpilogue ep) {
  using RM = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  Eigen::Map<const RM, 0, Eigen::OuterStride<>> b(B, K, N, Eigen::OuterStride<>(ldb));
  Eigen::Map<RM, 0, Eigen::OuterStride<>> c(C, M, N, Eigen::OuterStride<>(ldc));
  if (accumulate) {
    c.noalias() += a * b;
    return;
  }
  c.noalias() = a * b;
  const T* bias = static_cast<const T*>(ep.bias);
  if (!bias && !ep.relu) return;
  for (int i = 0; i < M; ++i)
    for (int j = 0; j < N; ++j) {
      T v = c(i, j) + (bias ? bias[j] : T(0));
      c(i, j) = ep.relu ? std::max(v, T(0)) : v;
    }
}

// Eigen path: row-major or column-major views keep Eigen on its GEMM kernels without copies.
template <class T>
void gemm_eigen(int M, int N, int K, const T* A, std::ptrdiff_t sai, std::ptrdiff_t sap, const T* B,
                std::ptrdiff_t ldb, T* C, std::ptrdiff_t ldc, bool accumulate, GemmEpilogue ep) {
  using RM = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  using CM = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor>;
  using Dyn = Eigen::Stride<Eigen::Dynamic, Eigen::Dynamic>;
  if (sap == 1) {
    Eigen::Map<const RM, 0, Eigen::OuterStride<>> a(A, M, K, Eigen::OuterStride<>(sai));
    gemm_eigen_with<T>(a, M, N, K, B, ldb, C, ldc, accumulate, ep);
  } else if (sai == 1) {
    Eigen::Map<const CM, 0, Eigen::OuterStride<>> a(A, M, K, Eigen::OuterStride<>(sap));
    gemm_eigen_with<T>(a, M, N, K, B, ldb, C, ldc, accumulate, ep);
  } else {
    Eigen::Map<const RM, 0, Dyn> a(A, M, K, Dyn(sai, sap));
    gemm_eigen_with<T>(a, M, N, K, B, ldb, C, ldc, accumulate, ep);
  }
}

#if defined(__AVX512F__)
inline void store(float* dst, __mmask16 m, __m512 r, bool acc, __m512 bias, bool relu) {
  if (acc) {
    r = _mm512_add_ps(r, _mm512_maskz_loadu_ps(m, dst));
  } else {
    r = _mm512_add_ps(r, bias);
    if (relu) r = _mm512_max_ps(r, _mm512_setzero_ps());
  }
  _mm512_mask_storeu_ps(dst, m, r);
}

// clang-format off
// Register-blocked micro-kernels, unrolled by hand (GCC does not keep an array of 24 zmm
// accumulators in registers): C[MR x 16*NV] (+)= sum_p A'(i, p) B(p, :), tail masks the last
// vector; without accumulate the epilogue adds the bias and applies ReLU.
void kernel_1x1(int K, const float* A, std::ptrdiff_t sai, std::ptrdiff_t sap, const float* B,
                std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc, __mmask16 tail, bool acc,
                const float* bias, bool relu) {
  __m512 c00 = _mm512_setzero_ps();
  for (int p = 0; p < K; ++p) {
    const float* b = B + p * ldb;
    const __m512 b0 = _mm512_maskz_loadu_ps(tail, b + 0);
    const float* a = A + p * sap;
    { const __m512 x = _mm512_set1_ps(a[0]);
      c00 = _mm512_fmadd_ps(x, b0, c00); }
  }
  const __m512 zero = _mm512_setzero_ps();
  { const __mmask16 m = tail;
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 0) : zero;
    store(C + 0 * ldc + 0, m, c00, acc, bb, relu);
  }
}
void kernel_1x2(int K, const float* A, std::ptrdiff_t sai, std::ptrdiff_t sap, const float* B,
                std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc, __mmask16 tail, bool acc,
                const float* bias, bool relu) {
  __m512 c00 = _mm512_setzero_ps(); __m512 c01 = _mm512_setzero_ps();
  for (int p = 0; p < K; ++p) {
    const float* b = B + p * ldb;
    const __m512 b0 = _mm512_loadu_ps(b + 0);
    const __m512 b1 = _mm512_maskz_loadu_ps(tail, b + 16);
    const float* a = A + p * sap;
    { const __m512 x = _mm512_set1_ps(a[0]);
      c00 = _mm512_fmadd_ps(x, b0, c00); c01 = _mm512_fmadd_ps(x, b1, c01); }
  }
  const __m512 zero = _mm512_setzero_ps();
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 0) : zero;
    store(C + 0 * ldc + 0, m, c00, acc, bb, relu);
  }
  { const __mmask16 m = tail;
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 16) : zero;
    store(C + 0 * ldc + 16, m, c01, acc, bb, relu);
  }
}
void kernel_1x3(int K, const float* A, std::ptrdiff_t sai, std::ptrdiff_t sap, const float* B,
                std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc, __mmask16 tail, bool acc,
                const float* bias, bool relu) {
  __m512 c00 = _mm512_setzero_ps(); __m512 c01 = _mm512_setzero_ps(); __m512 c02 = _mm512_setzero_ps();
  for (int p = 0; p < K; ++p) {
    const float* b = B + p * ldb;
    const __m512 b0 = _mm512_loadu_ps(b + 0);
    const __m512 b1 = _mm512_loadu_ps(b + 16);
    const __m512 b2 = _mm512_maskz_loadu_ps(tail, b + 32);
    const float* a = A + p * sap;
    { const __m512 x = _mm512_set1_ps(a[0]);
      c00 = _mm512_fmadd_ps(x, b0, c00); c01 = _mm512_fmadd_ps(x, b1, c01); c02 = _mm512_fmadd_ps(x, b2, c02); }
  }
  const __m512 zero = _mm512_setzero_ps();
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 0) : zero;
    store(C + 0 * ldc + 0, m, c00, acc, bb, relu);
  }
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 16) : zero;
    store(C + 0 * ldc + 16, m, c01, acc, bb, relu);
  }
  { const __mmask16 m = tail;
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 32) : zero;
    store(C + 0 * ldc + 32, m, c02, acc, bb, relu);
  }
}
void kernel_1x4(int K, const float* A, std::ptrdiff_t sai, std::ptrdiff_t sap, const float* B,
                std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc, __mmask16 tail, bool acc,
                const float* bias, bool relu) {
  __m512 c00 = _mm512_setzero_ps(); __m512 c01 = _mm512_setzero_ps(); __m512 c02 = _mm512_setzero_ps(); __m512 c03 = _mm512_setzero_ps();
  for (int p = 0; p < K; ++p) {
    const float* b = B + p * ldb;
    const __m512 b0 = _mm512_loadu_ps(b + 0);
    const __m512 b1 = _mm512_loadu_ps(b + 16);
    const __m512 b2 = _mm512_loadu_ps(b + 32);
    const __m512 b3 = _mm512_maskz_loadu_ps(tail, b + 48);
    const float* a = A + p * sap;
    { const __m512 x = _mm512_set1_ps(a[0]);
      c00 = _mm512_fmadd_ps(x, b0, c00); c01 = _mm512_fmadd_ps(x, b1, c01); c02 = _mm512_fmadd_ps(x, b2, c02); c03 = _mm512_fmadd_ps(x, b3, c03); }
  }
  const __m512 zero = _mm512_setzero_ps();
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 0) : zero;
    store(C + 0 * ldc + 0, m, c00, acc, bb, relu);
  }
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 16) : zero;
    store(C + 0 * ldc + 16, m, c01, acc, bb, relu);
  }
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 32) : zero;
    store(C + 0 * ldc + 32, m, c02, acc, bb, relu);
  }
  { const __mmask16 m = tail;
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 48) : zero;
    store(C + 0 * ldc + 48, m, c03, acc, bb, relu);
  }
}
void kernel_2x1(int K, const float* A, std::ptrdiff_t sai, std::ptrdiff_t sap, const float* B,
                std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc, __mmask16 tail, bool acc,
                const float* bias, bool relu) {
  __m512 c00 = _mm512_setzero_ps();
  __m512 c10 = _mm512_setzero_ps();
  for (int p = 0; p < K; ++p) {
    const float* b = B + p * ldb;
    const __m512 b0 = _mm512_maskz_loadu_ps(tail, b + 0);
    const float* a = A + p * sap;
    { const __m512 x = _mm512_set1_ps(a[0]);
      c00 = _mm512_fmadd_ps(x, b0, c00); }
    { const __m512 x = _mm512_set1_ps(a[1 * sai]);
      c10 = _mm512_fmadd_ps(x, b0, c10); }
  }
  const __m512 zero = _mm512_setzero_ps();
  { const __mmask16 m = tail;
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 0) : zero;
    store(C + 0 * ldc + 0, m, c00, acc, bb, relu);
    store(C + 1 * ldc + 0, m, c10, acc, bb, relu);
  }
}
void kernel_2x2(int K, const float* A, std::ptrdiff_t sai, std::ptrdiff_t sap, const float* B,
                std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc, __mmask16 tail, bool acc,
                const float* bias, bool relu) {
  __m512 c00 = _mm512_setzero_ps(); __m512 c01 = _mm512_setzero_ps();
  __m512 c10 = _mm512_setzero_ps(); __m512 c11 = _mm512_setzero_ps();
  for (int p = 0; p < K; ++p) {
    const float* b = B + p * ldb;
    const __m512 b0 = _mm512_loadu_ps(b + 0);
    const __m512 b1 = _mm512_maskz_loadu_ps(tail, b + 16);
    const float* a = A + p * sap;
    { const __m512 x = _mm512_set1_ps(a[0]);
      c00 = _mm512_fmadd_ps(x, b0, c00); c01 = _mm512_fmadd_ps(x, b1, c01); }
    { const __m512 x = _mm512_set1_ps(a[1 * sai]);
      c10 = _mm512_fmadd_ps(x, b0, c10); c11 = _mm512_fmadd_ps(x, b1, c11); }
  }
  const __m512 zero = _mm512_setzero_ps();
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 0) : zero;
    store(C + 0 * ldc + 0, m, c00, acc, bb, relu);
    store(C + 1 * ldc + 0, m, c10, acc, bb, relu);
  }
  { const __mmask16 m = tail;
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 16) : zero;
    store(C + 0 * ldc + 16, m, c01, acc, bb, relu);
    store(C + 1 * ldc + 16, m, c11, acc, bb, relu);
  }
}
void kernel_2x3(int K, const float* A, std::ptrdiff_t sai, std::ptrdiff_t sap, const float* B,
                std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc, __mmask16 tail, bool acc,
                const float* bias, bool relu) {
  __m512 c00 = _mm512_setzero_ps(); __m512 c01 = _mm512_setzero_ps(); __m512 c02 = _mm512_setzero_ps();
  __m512 c10 = _mm512_setzero_ps(); __m512 c11 = _mm512_setzero_ps(); __m512 c12 = _mm512_setzero_ps();
  for (int p = 0; p < K; ++p) {
    const float* b = B + p * ldb;
    const __m512 b0 = _mm512_loadu_ps(b + 0);
    const __m512 b1 = _mm512_loadu_ps(b + 16);
    const __m512 b2 = _mm512_maskz_loadu_ps(tail, b + 32);
    const float* a = A + p * sap;
    { const __m512 x = _mm512_set1_ps(a[0]);
      c00 = _mm512_fmadd_ps(x, b0, c00); c01 = _mm512_fmadd_ps(x, b1, c01); c02 = _mm512_fmadd_ps(x, b2, c02); }
    { const __m512 x = _mm512_set1_ps(a[1 * sai]);
      c10 = _mm512_fmadd_ps(x, b0, c10); c11 = _mm512_fmadd_ps(x, b1, c11); c12 = _mm512_fmadd_ps(x, b2, c12); }
  }
  const __m512 zero = _mm512_setzero_ps();
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 0) : zero;
    store(C + 0 * ldc + 0, m, c00, acc, bb, relu);
    store(C + 1 * ldc + 0, m, c10, acc, bb, relu);
  }
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 16) : zero;
    store(C + 0 * ldc + 16, m, c01, acc, bb, relu);
    store(C + 1 * ldc + 16, m, c11, acc, bb, relu);
  }
  { const __mmask16 m = tail;
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 32) : zero;
    store(C + 0 * ldc + 32, m, c02, acc, bb, relu);
    store(C + 1 * ldc + 32, m, c12, acc, bb, relu);
  }
}
void kernel_2x4(int K, const float* A, std::ptrdiff_t sai, std::ptrdiff_t sap, const float* B,
                std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc, __mmask16 tail, bool acc,
                const float* bias, bool relu) {
  __m512 c00 = _mm512_setzero_ps(); __m512 c01 = _mm512_setzero_ps(); __m512 c02 = _mm512_setzero_ps(); __m512 c03 = _mm512_setzero_ps();
  __m512 c10 = _mm512_setzero_ps(); __m512 c11 = _mm512_setzero_ps(); __m512 c12 = _mm512_setzero_ps(); __m512 c13 = _mm512_setzero_ps();
  for (int p = 0; p < K; ++p) {
    const float* b = B + p * ldb;
    const __m512 b0 = _mm512_loadu_ps(b + 0);
    const __m512 b1 = _mm512_loadu_ps(b + 16);
    const __m512 b2 = _mm512_loadu_ps(b + 32);
    const __m512 b3 = _mm512_maskz_loadu_ps(tail, b + 48);
    const float* a = A + p * sap;
    { const __m512 x = _mm512_set1_ps(a[0]);
      c00 = _mm512_fmadd_ps(x, b0, c00); c01 = _mm512_fmadd_ps(x, b1, c01); c02 = _mm512_fmadd_ps(x, b2, c02); c03 = _mm512_fmadd_ps(x, b3, c03); }
    { const __m512 x = _mm512_set1_ps(a[1 * sai]);
      c10 = _mm512_fmadd_ps(x, b0, c10); c11 = _mm512_fmadd_ps(x, b1, c11); c12 = _mm512_fmadd_ps(x, b2, c12); c13 = _mm512_fmadd_ps(x, b3, c13); }
  }
  const __m512 zero = _mm512_setzero_ps();
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 0) : zero;
    store(C + 0 * ldc + 0, m, c00, acc, bb, relu);
    store(C + 1 * ldc + 0, m, c10, acc, bb, relu);
  }
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 16) : zero;
    store(C + 0 * ldc + 16, m, c01, acc, bb, relu);
    store(C + 1 * ldc + 16, m, c11, acc, bb, relu);
  }
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 32) : zero;
    store(C + 0 * ldc + 32, m, c02, acc, bb, relu);
    store(C + 1 * ldc + 32, m, c12, acc, bb, relu);
  }
  { const __mmask16 m = tail;
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 48) : zero;
    store(C + 0 * ldc + 48, m, c03, acc, bb, relu);
    store(C + 1 * ldc + 48, m, c13, acc, bb, relu);
  }
}
void kernel_3x1(int K, const float* A, std::ptrdiff_t sai, std::ptrdiff_t sap, const float* B,
                std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc, __mmask16 tail, bool acc,
                const float* bias, bool relu) {
  __m512 c00 = _mm512_setzero_ps();
  __m512 c10 = _mm512_setzero_ps();
  __m512 c20 = _mm512_setzero_ps();
  for (int p = 0; p < K; ++p) {
    const float* b = B + p * ldb;
    const __m512 b0 = _mm512_maskz_loadu_ps(tail, b + 0);
    const float* a = A + p * sap;
    { const __m512 x = _mm512_set1_ps(a[0]);
      c00 = _mm512_fmadd_ps(x, b0, c00); }
    { const __m512 x = _mm512_set1_ps(a[1 * sai]);
      c10 = _mm512_fmadd_ps(x, b0, c10); }
    { const __m512 x = _mm512_set1_ps(a[2 * sai]);
      c20 = _mm512_fmadd_ps(x, b0, c20); }
  }
  const __m512 zero = _mm512_setzero_ps();
  { const __mmask16 m = tail;
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 0) : zero;
    store(C + 0 * ldc + 0, m, c00, acc, bb, relu);
    store(C + 1 * ldc + 0, m, c10, acc, bb, relu);
    store(C + 2 * ldc + 0, m, c20, acc, bb, relu);
  }
}
void kernel_3x2(int K, const float* A, std::ptrdiff_t sai, std::ptrdiff_t sap, const float* B,
                std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc, __mmask16 tail, bool acc,
                const float* bias, bool relu) {
  __m512 c00 = _mm512_setzero_ps(); __m512 c01 = _mm512_setzero_ps();
  __m512 c10 = _mm512_setzero_ps(); __m512 c11 = _mm512_setzero_ps();
  __m512 c20 = _mm512_setzero_ps(); __m512 c21 = _mm512_setzero_ps();
  for (int p = 0; p < K; ++p) {
    const float* b = B + p * ldb;
    const __m512 b0 = _mm512_loadu_ps(b + 0);
    const __m512 b1 = _mm512_maskz_loadu_ps(tail, b + 16);
    const float* a = A + p * sap;
    { const __m512 x = _mm512_set1_ps(a[0]);
      c00 = _mm512_fmadd_ps(x, b0, c00); c01 = _mm512_fmadd_ps(x, b1, c01); }
    { const __m512 x = _mm512_set1_ps(a[1 * sai]);
      c10 = _mm512_fmadd_ps(x, b0, c10); c11 = _mm512_fmadd_ps(x, b1, c11); }
    { const __m512 x = _mm512_set1_ps(a[2 * sai]);
      c20 = _mm512_fmadd_ps(x, b0, c20); c21 = _mm512_fmadd_ps(x, b1, c21); }
  }
  const __m512 zero = _mm512_setzero_ps();
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 0) : zero;
    store(C + 0 * ldc + 0, m, c00, acc, bb, relu);
    store(C + 1 * ldc + 0, m, c10, acc, bb, relu);
    store(C + 2 * ldc + 0, m, c20, acc, bb, relu);
  }
  { const __mmask16 m = tail;
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 16) : zero;
    store(C + 0 * ldc + 16, m, c01, acc, bb, relu);
    store(C + 1 * ldc + 16, m, c11, acc, bb, relu);
    store(C + 2 * ldc + 16, m, c21, acc, bb, relu);
  }
}
void kernel_3x3(int K, const float* A, std::ptrdiff_t sai, std::ptrdiff_t sap, const float* B,
                std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc, __mmask16 tail, bool acc,
                const float* bias, bool relu) {
  __m512 c00 = _mm512_setzero_ps(); __m512 c01 = _mm512_setzero_ps(); __m512 c02 = _mm512_setzero_ps();
  __m512 c10 = _mm512_setzero_ps(); __m512 c11 = _mm512_setzero_ps(); __m512 c12 = _mm512_setzero_ps();
  __m512 c20 = _mm512_setzero_ps(); __m512 c21 = _mm512_setzero_ps(); __m512 c22 = _mm512_setzero_ps();
  for (int p = 0; p < K; ++p) {
    const float* b = B + p * ldb;
    const __m512 b0 = _mm512_loadu_ps(b + 0);
    const __m512 b1 = _mm512_loadu_ps(b + 16);
    const __m512 b2 = _mm512_maskz_loadu_ps(tail, b + 32);
    const float* a = A + p * sap;
    { const __m512 x = _mm512_set1_ps(a[0]);
      c00 = _mm512_fmadd_ps(x, b0, c00); c01 = _mm512_fmadd_ps(x, b1, c01); c02 = _mm512_fmadd_ps(x, b2, c02); }
    { const __m512 x = _mm512_set1_ps(a[1 * sai]);
      c10 = _mm512_fmadd_ps(x, b0, c10); c11 = _mm512_fmadd_ps(x, b1, c11); c12 = _mm512_fmadd_ps(x, b2, c12); }
    { const __m512 x = _mm512_set1_ps(a[2 * sai]);
      c20 = _mm512_fmadd_ps(x, b0, c20); c21 = _mm512_fmadd_ps(x, b1, c21); c22 = _mm512_fmadd_ps(x, b2, c22); }
  }
  const __m512 zero = _mm512_setzero_ps();
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 0) : zero;
    store(C + 0 * ldc + 0, m, c00, acc, bb, relu);
    store(C + 1 * ldc + 0, m, c10, acc, bb, relu);
    store(C + 2 * ldc + 0, m, c20, acc, bb, relu);
  }
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 16) : zero;
    store(C + 0 * ldc + 16, m, c01, acc, bb, relu);
    store(C + 1 * ldc + 16, m, c11, acc, bb, relu);
    store(C + 2 * ldc + 16, m, c21, acc, bb, relu);
  }
  { const __mmask16 m = tail;
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 32) : zero;
    store(C + 0 * ldc + 32, m, c02, acc, bb, relu);
    store(C + 1 * ldc + 32, m, c12, acc, bb, relu);
    store(C + 2 * ldc + 32, m, c22, acc, bb, relu);
  }
}
void kernel_3x4(int K, const float* A, std::ptrdiff_t sai, std::ptrdiff_t sap, const float* B,
                std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc, __mmask16 tail, bool acc,
                const float* bias, bool relu) {
  __m512 c00 = _mm512_setzero_ps(); __m512 c01 = _mm512_setzero_ps(); __m512 c02 = _mm512_setzero_ps(); __m512 c03 = _mm512_setzero_ps();
  __m512 c10 = _mm512_setzero_ps(); __m512 c11 = _mm512_setzero_ps(); __m512 c12 = _mm512_setzero_ps(); __m512 c13 = _mm512_setzero_ps();
  __m512 c20 = _mm512_setzero_ps(); __m512 c21 = _mm512_setzero_ps(); __m512 c22 = _mm512_setzero_ps(); __m512 c23 = _mm512_setzero_ps();
  for (int p = 0; p < K; ++p) {
    const float* b = B + p * ldb;
    const __m512 b0 = _mm512_loadu_ps(b + 0);
    const __m512 b1 = _mm512_loadu_ps(b + 16);
    const __m512 b2 = _mm512_loadu_ps(b + 32);
    const __m512 b3 = _mm512_maskz_loadu_ps(tail, b + 48);
    const float* a = A + p * sap;
    { const __m512 x = _mm512_set1_ps(a[0]);
      c00 = _mm512_fmadd_ps(x, b0, c00); c01 = _mm512_fmadd_ps(x, b1, c01); c02 = _mm512_fmadd_ps(x, b2, c02); c03 = _mm512_fmadd_ps(x, b3, c03); }
    { const __m512 x = _mm512_set1_ps(a[1 * sai]);
      c10 = _mm512_fmadd_ps(x, b0, c10); c11 = _mm512_fmadd_ps(x, b1, c11); c12 = _mm512_fmadd_ps(x, b2, c12); c13 = _mm512_fmadd_ps(x, b3, c13); }
    { const __m512 x = _mm512_set1_ps(a[2 * sai]);
      c20 = _mm512_fmadd_ps(x, b0, c20); c21 = _mm512_fmadd_ps(x, b1, c21); c22 = _mm512_fmadd_ps(x, b2, c22); c23 = _mm512_fmadd_ps(x, b3, c23); }
  }
  const __m512 zero = _mm512_setzero_ps();
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 0) : zero;
    store(C + 0 * ldc + 0, m, c00, acc, bb, relu);
    store(C + 1 * ldc + 0, m, c10, acc, bb, relu);
    store(C + 2 * ldc + 0, m, c20, acc, bb, relu);
  }
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 16) : zero;
    store(C + 0 * ldc + 16, m, c01, acc, bb, relu);
    store(C + 1 * ldc + 16, m, c11, acc, bb, relu);
    store(C + 2 * ldc + 16, m, c21, acc, bb, relu);
  }
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 32) : zero;
    store(C + 0 * ldc + 32, m, c02, acc, bb, relu);
    store(C + 1 * ldc + 32, m, c12, acc, bb, relu);
    store(C + 2 * ldc + 32, m, c22, acc, bb, relu);
  }
  { const __mmask16 m = tail;
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 48) : zero;
    store(C + 0 * ldc + 48, m, c03, acc, bb, relu);
    store(C + 1 * ldc + 48, m, c13, acc, bb, relu);
    store(C + 2 * ldc + 48, m, c23, acc, bb, relu);
  }
}
void kernel_4x1(int K, const float* A, std::ptrdiff_t sai, std::ptrdiff_t sap, const float* B,
                std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc, __mmask16 tail, bool acc,
                const float* bias, bool relu) {
  __m512 c00 = _mm512_setzero_ps();
  __m512 c10 = _mm512_setzero_ps();
  __m512 c20 = _mm512_setzero_ps();
  __m512 c30 = _mm512_setzero_ps();
  for (int p = 0; p < K; ++p) {
    const float* b = B + p * ldb;
    const __m512 b0 = _mm512_maskz_loadu_ps(tail, b + 0);
    const float* a = A + p * sap;
    { const __m512 x = _mm512_set1_ps(a[0]);
      c00 = _mm512_fmadd_ps(x, b0, c00); }
    { const __m512 x = _mm512_set1_ps(a[1 * sai]);
      c10 = _mm512_fmadd_ps(x, b0, c10); }
    { const __m512 x = _mm512_set1_ps(a[2 * sai]);
      c20 = _mm512_fmadd_ps(x, b0, c20); }
    { const __m512 x = _mm512_set1_ps(a[3 * sai]);
      c30 = _mm512_fmadd_ps(x, b0, c30); }
  }
  const __m512 zero = _mm512_setzero_ps();
  { const __mmask16 m = tail;
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 0) : zero;
    store(C + 0 * ldc + 0, m, c00, acc, bb, relu);
    store(C + 1 * ldc + 0, m, c10, acc, bb, relu);
    store(C + 2 * ldc + 0, m, c20, acc, bb, relu);
    store(C + 3 * ldc + 0, m, c30, acc, bb, relu);
  }
}
void kernel_4x2(int K, const float* A, std::ptrdiff_t sai, std::ptrdiff_t sap, const float* B,
                std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc, __mmask16 tail, bool acc,
                const float* bias, bool relu) {
  __m512 c00 = _mm512_setzero_ps(); __m512 c01 = _mm512_setzero_ps();
  __m512 c10 = _mm512_setzero_ps(); __m512 c11 = _mm512_setzero_ps();
  __m512 c20 = _mm512_setzero_ps(); __m512 c21 = _mm512_setzero_ps();
  __m512 c30 = _mm512_setzero_ps(); __m512 c31 = _mm512_setzero_ps();
  for (int p = 0; p < K; ++p) {
    const float* b = B + p * ldb;
    const __m512 b0 = _mm512_loadu_ps(b + 0);
    const __m512 b1 = _mm512_maskz_loadu_ps(tail, b + 16);
    const float* a = A + p * sap;
    { const __m512 x = _mm512_set1_ps(a[0]);
      c00 = _mm512_fmadd_ps(x, b0, c00); c01 = _mm512_fmadd_ps(x, b1, c01); }
    { const __m512 x = _mm512_set1_ps(a[1 * sai]);
      c10 = _mm512_fmadd_ps(x, b0, c10); c11 = _mm512_fmadd_ps(x, b1, c11); }
    { const __m512 x = _mm512_set1_ps(a[2 * sai]);
      c20 = _mm512_fmadd_ps(x, b0, c20); c21 = _mm512_fmadd_ps(x, b1, c21); }
    { const __m512 x = _mm512_set1_ps(a[3 * sai]);
      c30 = _mm512_fmadd_ps(x, b0, c30); c31 = _mm512_fmadd_ps(x, b1, c31); }
  }
  const __m512 zero = _mm512_setzero_ps();
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 0) : zero;
    store(C + 0 * ldc + 0, m, c00, acc, bb, relu);
    store(C + 1 * ldc + 0, m, c10, acc, bb, relu);
    store(C + 2 * ldc + 0, m, c20, acc, bb, relu);
    store(C + 3 * ldc + 0, m, c30, acc, bb, relu);
  }
  { const __mmask16 m = tail;
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 16) : zero;
    store(C + 0 * ldc + 16, m, c01, acc, bb, relu);
    store(C + 1 * ldc + 16, m, c11, acc, bb, relu);
    store(C + 2 * ldc + 16, m, c21, acc, bb, relu);
    store(C + 3 * ldc + 16, m, c31, acc, bb, relu);
  }
}
void kernel_4x3(int K, const float* A, std::ptrdiff_t sai, std::ptrdiff_t sap, const float* B,
                std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc, __mmask16 tail, bool acc,
                const float* bias, bool relu) {
  __m512 c00 = _mm512_setzero_ps(); __m512 c01 = _mm512_setzero_ps(); __m512 c02 = _mm512_setzero_ps();
  __m512 c10 = _mm512_setzero_ps(); __m512 c11 = _mm512_setzero_ps(); __m512 c12 = _mm512_setzero_ps();
  __m512 c20 = _mm512_setzero_ps(); __m512 c21 = _mm512_setzero_ps(); __m512 c22 = _mm512_setzero_ps();
  __m512 c30 = _mm512_setzero_ps(); __m512 c31 = _mm512_setzero_ps(); __m512 c32 = _mm512_setzero_ps();
  for (int p = 0; p < K; ++p) {
    const float* b = B + p * ldb;
    const __m512 b0 = _mm512_loadu_ps(b + 0);
    const __m512 b1 = _mm512_loadu_ps(b + 16);
    const __m512 b2 = _mm512_maskz_loadu_ps(tail, b + 32);
    const float* a = A + p * sap;
    { const __m512 x = _mm512_set1_ps(a[0]);
      c00 = _mm512_fmadd_ps(x, b0, c00); c01 = _mm512_fmadd_ps(x, b1, c01); c02 = _mm512_fmadd_ps(x, b2, c02); }
    { const __m512 x = _mm512_set1_ps(a[1 * sai]);
      c10 = _mm512_fmadd_ps(x, b0, c10); c11 = _mm512_fmadd_ps(x, b1, c11); c12 = _mm512_fmadd_ps(x, b2, c12); }
    { const __m512 x = _mm512_set1_ps(a[2 * sai]);
      c20 = _mm512_fmadd_ps(x, b0, c20); c21 = _mm512_fmadd_ps(x, b1, c21); c22 = _mm512_fmadd_ps(x, b2, c22); }
    { const __m512 x = _mm512_set1_ps(a[3 * sai]);
      c30 = _mm512_fmadd_ps(x, b0, c30); c31 = _mm512_fmadd_ps(x, b1, c31); c32 = _mm512_fmadd_ps(x, b2, c32); }
  }
  const __m512 zero = _mm512_setzero_ps();
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 0) : zero;
    store(C + 0 * ldc + 0, m, c00, acc, bb, relu);
    store(C + 1 * ldc + 0, m, c10, acc, bb, relu);
    store(C + 2 * ldc + 0, m, c20, acc, bb, relu);
    store(C + 3 * ldc + 0, m, c30, acc, bb, relu);
  }
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 16) : zero;
    store(C + 0 * ldc + 16, m, c01, acc, bb, relu);
    store(C + 1 * ldc + 16, m, c11, acc, bb, relu);
    store(C + 2 * ldc + 16, m, c21, acc, bb, relu);
    store(C + 3 * ldc + 16, m, c31, acc, bb, relu);
  }
  { const __mmask16 m = tail;
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 32) : zero;
    store(C + 0 * ldc + 32, m, c02, acc, bb, relu);
    store(C + 1 * ldc + 32, m, c12, acc, bb, relu);
    store(C + 2 * ldc + 32, m, c22, acc, bb, relu);
    store(C + 3 * ldc + 32, m, c32, acc, bb, relu);
  }
}
void kernel_4x4(int K, const float* A, std::ptrdiff_t sai, std::ptrdiff_t sap, const float* B,
                std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc, __mmask16 tail, bool acc,
                const float* bias, bool relu) {
  __m512 c00 = _mm512_setzero_ps(); __m512 c01 = _mm512_setzero_ps(); __m512 c02 = _mm512_setzero_ps(); __m512 c03 = _mm512_setzero_ps();
  __m512 c10 = _mm512_setzero_ps(); __m512 c11 = _mm512_setzero_ps(); __m512 c12 = _mm512_setzero_ps(); __m512 c13 = _mm512_setzero_ps();
  __m512 c20 = _mm512_setzero_ps(); __m512 c21 = _mm512_setzero_ps(); __m512 c22 = _mm512_setzero_ps(); __m512 c23 = _mm512_setzero_ps();
  __m512 c30 = _mm512_setzero_ps(); __m512 c31 = _mm512_setzero_ps(); __m512 c32 = _mm512_setzero_ps(); __m512 c33 = _mm512_setzero_ps();
  for (int p = 0; p < K; ++p) {
    const float* b = B + p * ldb;
    const __m512 b0 = _mm512_loadu_ps(b + 0);
    const __m512 b1 = _mm512_loadu_ps(b + 16);
    const __m512 b2 = _mm512_loadu_ps(b + 32);
    const __m512 b3 = _mm512_maskz_loadu_ps(tail, b + 48);
    const float* a = A + p * sap;
    { const __m512 x = _mm512_set1_ps(a[0]);
      c00 = _mm512_fmadd_ps(x, b0, c00); c01 = _mm512_fmadd_ps(x, b1, c01); c02 = _mm512_fmadd_ps(x, b2, c02); c03 = _mm512_fmadd_ps(x, b3, c03); }
    { const __m512 x = _mm512_set1_ps(a[1 * sai]);
      c10 = _mm512_fmadd_ps(x, b0, c10); c11 = _mm512_fmadd_ps(x, b1, c11); c12 = _mm512_fmadd_ps(x, b2, c12); c13 = _mm512_fmadd_ps(x, b3, c13); }
    { const __m512 x = _mm512_set1_ps(a[2 * sai]);
      c20 = _mm512_fmadd_ps(x, b0, c20); c21 = _mm512_fmadd_ps(x, b1, c21); c22 = _mm512_fmadd_ps(x, b2, c22); c23 = _mm512_fmadd_ps(x, b3, c23); }
    { const __m512 x = _mm512_set1_ps(a[3 * sai]);
      c30 = _mm512_fmadd_ps(x, b0, c30); c31 = _mm512_fmadd_ps(x, b1, c31); c32 = _mm512_fmadd_ps(x, b2, c32); c33 = _mm512_fmadd_ps(x, b3, c33); }
  }
  const __m512 zero = _mm512_setzero_ps();
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 0) : zero;
    store(C + 0 * ldc + 0, m, c00, acc, bb, relu);
    store(C + 1 * ldc + 0, m, c10, acc, bb, relu);
    store(C + 2 * ldc + 0, m, c20, acc, bb, relu);
    store(C + 3 * ldc + 0, m, c30, acc, bb, relu);
  }
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 16) : zero;
    store(C + 0 * ldc + 16, m, c01, acc, bb, relu);
    store(C + 1 * ldc + 16, m, c11, acc, bb, relu);
    store(C + 2 * ldc + 16, m, c21, acc, bb, relu);
    store(C + 3 * ldc + 16, m, c31, acc, bb, relu);
  }
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 32) : zero;
    store(C + 0 * ldc + 32, m, c02, acc, bb, relu);
    store(C + 1 * ldc + 32, m, c12, acc, bb, relu);
    store(C + 2 * ldc + 32, m, c22, acc, bb, relu);
    store(C + 3 * ldc + 32, m, c32, acc, bb, relu);
  }
  { const __mmask16 m = tail;
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 48) : zero;
    store(C + 0 * ldc + 48, m, c03, acc, bb, relu);
    store(C + 1 * ldc + 48, m, c13, acc, bb, relu);
    store(C + 2 * ldc + 48, m, c23, acc, bb, relu);
    store(C + 3 * ldc + 48, m, c33, acc, bb, relu);
  }
}
void kernel_5x1(int K, const float* A, std::ptrdiff_t sai, std::ptrdiff_t sap, const float* B,
                std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc, __mmask16 tail, bool acc,
                const float* bias, bool relu) {
  __m512 c00 = _mm512_setzero_ps();
  __m512 c10 = _mm512_setzero_ps();
  __m512 c20 = _mm512_setzero_ps();
  __m512 c30 = _mm512_setzero_ps();
  __m512 c40 = _mm512_setzero_ps();
  for (int p = 0; p < K; ++p) {
    const float* b = B + p * ldb;
    const __m512 b0 = _mm512_maskz_loadu_ps(tail, b + 0);
    const float* a = A + p * sap;
    { const __m512 x = _mm512_set1_ps(a[0]);
      c00 = _mm512_fmadd_ps(x, b0, c00); }
    { const __m512 x = _mm512_set1_ps(a[1 * sai]);
      c10 = _mm512_fmadd_ps(x, b0, c10); }
    { const __m512 x = _mm512_set1_ps(a[2 * sai]);
      c20 = _mm512_fmadd_ps(x, b0, c20); }
    { const __m512 x = _mm512_set1_ps(a[3 * sai]);
      c30 = _mm512_fmadd_ps(x, b0, c30); }
    { const __m512 x = _mm512_set1_ps(a[4 * sai]);
      c40 = _mm512_fmadd_ps(x, b0, c40); }
  }
  const __m512 zero = _mm512_setzero_ps();
  { const __mmask16 m = tail;
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 0) : zero;
    store(C + 0 * ldc + 0, m, c00, acc, bb, relu);
    store(C + 1 * ldc + 0, m, c10, acc, bb, relu);
    store(C + 2 * ldc + 0, m, c20, acc, bb, relu);
    store(C + 3 * ldc + 0, m, c30, acc, bb, relu);
    store(C + 4 * ldc + 0, m, c40, acc, bb, relu);
  }
}
void kernel_5x2(int K, const float* A, std::ptrdiff_t sai, std::ptrdiff_t sap, const float* B,
                std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc, __mmask16 tail, bool acc,
                const float* bias, bool relu) {
  __m512 c00 = _mm512_setzero_ps(); __m512 c01 = _mm512_setzero_ps();
  __m512 c10 = _mm512_setzero_ps(); __m512 c11 = _mm512_setzero_ps();
  __m512 c20 = _mm512_setzero_ps(); __m512 c21 = _mm512_setzero_ps();
  __m512 c30 = _mm512_setzero_ps(); __m512 c31 = _mm512_setzero_ps();
  __m512 c40 = _mm512_setzero_ps(); __m512 c41 = _mm512_setzero_ps();
  for (int p = 0; p < K; ++p) {
    const float* b = B + p * ldb;
    const __m512 b0 = _mm512_loadu_ps(b + 0);
    const __m512 b1 = _mm512_maskz_loadu_ps(tail, b + 16);
    const float* a = A + p * sap;
    { const __m512 x = _mm512_set1_ps(a[0]);
      c00 = _mm512_fmadd_ps(x, b0, c00); c01 = _mm512_fmadd_ps(x, b1, c01); }
    { const __m512 x = _mm512_set1_ps(a[1 * sai]);
      c10 = _mm512_fmadd_ps(x, b0, c10); c11 = _mm512_fmadd_ps(x, b1, c11); }
    { const __m512 x = _mm512_set1_ps(a[2 * sai]);
      c20 = _mm512_fmadd_ps(x, b0, c20); c21 = _mm512_fmadd_ps(x, b1, c21); }
    { const __m512 x = _mm512_set1_ps(a[3 * sai]);
      c30 = _mm512_fmadd_ps(x, b0, c30); c31 = _mm512_fmadd_ps(x, b1, c31); }
    { const __m512 x = _mm512_set1_ps(a[4 * sai]);
      c40 = _mm512_fmadd_ps(x, b0, c40); c41 = _mm512_fmadd_ps(x, b1, c41); }
  }
  const __m512 zero = _mm512_setzero_ps();
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 0) : zero;
    store(C + 0 * ldc + 0, m, c00, acc, bb, relu);
    store(C + 1 * ldc + 0, m, c10, acc, bb, relu);
    store(C + 2 * ldc + 0, m, c20, acc, bb, relu);
    store(C + 3 * ldc + 0, m, c30, acc, bb, relu);
    store(C + 4 * ldc + 0, m, c40, acc, bb, relu);
  }
  { const __mmask16 m = tail;
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 16) : zero;
    store(C + 0 * ldc + 16, m, c01, acc, bb, relu);
    store(C + 1 * ldc + 16, m, c11, acc, bb, relu);
    store(C + 2 * ldc + 16, m, c21, acc, bb, relu);
    store(C + 3 * ldc + 16, m, c31, acc, bb, relu);
    store(C + 4 * ldc + 16, m, c41, acc, bb, relu);
  }
}
void kernel_5x3(int K, const float* A, std::ptrdiff_t sai, std::ptrdiff_t sap, const float* B,
                std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc, __mmask16 tail, bool acc,
                const float* bias, bool relu) {
  __m512 c00 = _mm512_setzero_ps(); __m512 c01 = _mm512_setzero_ps(); __m512 c02 = _mm512_setzero_ps();
  __m512 c10 = _mm512_setzero_ps(); __m512 c11 = _mm512_setzero_ps(); __m512 c12 = _mm512_setzero_ps();
  __m512 c20 = _mm512_setzero_ps(); __m512 c21 = _mm512_setzero_ps(); __m512 c22 = _mm512_setzero_ps();
  __m512 c30 = _mm512_setzero_ps(); __m512 c31 = _mm512_setzero_ps(); __m512 c32 = _mm512_setzero_ps();
  __m512 c40 = _mm512_setzero_ps(); __m512 c41 = _mm512_setzero_ps(); __m512 c42 = _mm512_setzero_ps();
  for (int p = 0; p < K; ++p) {
    const float* b = B + p * ldb;
    const __m512 b0 = _mm512_loadu_ps(b + 0);
    const __m512 b1 = _mm512_loadu_ps(b + 16);
    const __m512 b2 = _mm512_maskz_loadu_ps(tail, b + 32);
    const float* a = A + p * sap;
    { const __m512 x = _mm512_set1_ps(a[0]);
      c00 = _mm512_fmadd_ps(x, b0, c00); c01 = _mm512_fmadd_ps(x, b1, c01); c02 = _mm512_fmadd_ps(x, b2, c02); }
    { const __m512 x = _mm512_set1_ps(a[1 * sai]);
      c10 = _mm512_fmadd_ps(x, b0, c10); c11 = _mm512_fmadd_ps(x, b1, c11); c12 = _mm512_fmadd_ps(x, b2, c12); }
    { const __m512 x = _mm512_set1_ps(a[2 * sai]);
      c20 = _mm512_fmadd_ps(x, b0, c20); c21 = _mm512_fmadd_ps(x, b1, c21); c22 = _mm512_fmadd_ps(x, b2, c22); }
    { const __m512 x = _mm512_set1_ps(a[3 * sai]);
      c30 = _mm512_fmadd_ps(x, b0, c30); c31 = _mm512_fmadd_ps(x, b1, c31); c32 = _mm512_fmadd_ps(x, b2, c32); }
    { const __m512 x = _mm512_set1_ps(a[4 * sai]);
      c40 = _mm512_fmadd_ps(x, b0, c40); c41 = _mm512_fmadd_ps(x, b1, c41); c42 = _mm512_fmadd_ps(x, b2, c42); }
  }
  const __m512 zero = _mm512_setzero_ps();
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 0) : zero;
    store(C + 0 * ldc + 0, m, c00, acc, bb, relu);
    store(C + 1 * ldc + 0, m, c10, acc, bb, relu);
    store(C + 2 * ldc + 0, m, c20, acc, bb, relu);
    store(C + 3 * ldc + 0, m, c30, acc, bb, relu);
    store(C + 4 * ldc + 0, m, c40, acc, bb, relu);
  }
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 16) : zero;
    store(C + 0 * ldc + 16, m, c01, acc, bb, relu);
    store(C + 1 * ldc + 16, m, c11, acc, bb, relu);
    store(C + 2 * ldc + 16, m, c21, acc, bb, relu);
    store(C + 3 * ldc + 16, m, c31, acc, bb, relu);
    store(C + 4 * ldc + 16, m, c41, acc, bb, relu);
  }
  { const __mmask16 m = tail;
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 32) : zero;
    store(C + 0 * ldc + 32, m, c02, acc, bb, relu);
    store(C + 1 * ldc + 32, m, c12, acc, bb, relu);
    store(C + 2 * ldc + 32, m, c22, acc, bb, relu);
    store(C + 3 * ldc + 32, m, c32, acc, bb, relu);
    store(C + 4 * ldc + 32, m, c42, acc, bb, relu);
  }
}
void kernel_5x4(int K, const float* A, std::ptrdiff_t sai, std::ptrdiff_t sap, const float* B,
                std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc, __mmask16 tail, bool acc,
                const float* bias, bool relu) {
  __m512 c00 = _mm512_setzero_ps(); __m512 c01 = _mm512_setzero_ps(); __m512 c02 = _mm512_setzero_ps(); __m512 c03 = _mm512_setzero_ps();
  __m512 c10 = _mm512_setzero_ps(); __m512 c11 = _mm512_setzero_ps(); __m512 c12 = _mm512_setzero_ps(); __m512 c13 = _mm512_setzero_ps();
  __m512 c20 = _mm512_setzero_ps(); __m512 c21 = _mm512_setzero_ps(); __m512 c22 = _mm512_setzero_ps(); __m512 c23 = _mm512_setzero_ps();
  __m512 c30 = _mm512_setzero_ps(); __m512 c31 = _mm512_setzero_ps(); __m512 c32 = _mm512_setzero_ps(); __m512 c33 = _mm512_setzero_ps();
  __m512 c40 = _mm512_setzero_ps(); __m512 c41 = _mm512_setzero_ps(); __m512 c42 = _mm512_setzero_ps(); __m512 c43 = _mm512_setzero_ps();
  for (int p = 0; p < K; ++p) {
    const float* b = B + p * ldb;
    const __m512 b0 = _mm512_loadu_ps(b + 0);
    const __m512 b1 = _mm512_loadu_ps(b + 16);
    const __m512 b2 = _mm512_loadu_ps(b + 32);
    const __m512 b3 = _mm512_maskz_loadu_ps(tail, b + 48);
    const float* a = A + p * sap;
    { const __m512 x = _mm512_set1_ps(a[0]);
      c00 = _mm512_fmadd_ps(x, b0, c00); c01 = _mm512_fmadd_ps(x, b1, c01); c02 = _mm512_fmadd_ps(x, b2, c02); c03 = _mm512_fmadd_ps(x, b3, c03); }
    { const __m512 x = _mm512_set1_ps(a[1 * sai]);
      c10 = _mm512_fmadd_ps(x, b0, c10); c11 = _mm512_fmadd_ps(x, b1, c11); c12 = _mm512_fmadd_ps(x, b2, c12); c13 = _mm512_fmadd_ps(x, b3, c13); }
    { const __m512 x = _mm512_set1_ps(a[2 * sai]);
      c20 = _mm512_fmadd_ps(x, b0, c20); c21 = _mm512_fmadd_ps(x, b1, c21); c22 = _mm512_fmadd_ps(x, b2, c22); c23 = _mm512_fmadd_ps(x, b3, c23); }
    { const __m512 x = _mm512_set1_ps(a[3 * sai]);
      c30 = _mm512_fmadd_ps(x, b0, c30); c31 = _mm512_fmadd_ps(x, b1, c31); c32 = _mm512_fmadd_ps(x, b2, c32); c33 = _mm512_fmadd_ps(x, b3, c33); }
    { const __m512 x = _mm512_set1_ps(a[4 * sai]);
      c40 = _mm512_fmadd_ps(x, b0, c40); c41 = _mm512_fmadd_ps(x, b1, c41); c42 = _mm512_fmadd_ps(x, b2, c42); c43 = _mm512_fmadd_ps(x, b3, c43); }
  }
  const __m512 zero = _mm512_setzero_ps();
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 0) : zero;
    store(C + 0 * ldc + 0, m, c00, acc, bb, relu);
    store(C + 1 * ldc + 0, m, c10, acc, bb, relu);
    store(C + 2 * ldc + 0, m, c20, acc, bb, relu);
    store(C + 3 * ldc + 0, m, c30, acc, bb, relu);
    store(C + 4 * ldc + 0, m, c40, acc, bb, relu);
  }
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 16) : zero;
    store(C + 0 * ldc + 16, m, c01, acc, bb, relu);
    store(C + 1 * ldc + 16, m, c11, acc, bb, relu);
    store(C + 2 * ldc + 16, m, c21, acc, bb, relu);
    store(C + 3 * ldc + 16, m, c31, acc, bb, relu);
    store(C + 4 * ldc + 16, m, c41, acc, bb, relu);
  }
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 32) : zero;
    store(C + 0 * ldc + 32, m, c02, acc, bb, relu);
    store(C + 1 * ldc + 32, m, c12, acc, bb, relu);
    store(C + 2 * ldc + 32, m, c22, acc, bb, relu);
    store(C + 3 * ldc + 32, m, c32, acc, bb, relu);
    store(C + 4 * ldc + 32, m, c42, acc, bb, relu);
  }
  { const __mmask16 m = tail;
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 48) : zero;
    store(C + 0 * ldc + 48, m, c03, acc, bb, relu);
    store(C + 1 * ldc + 48, m, c13, acc, bb, relu);
    store(C + 2 * ldc + 48, m, c23, acc, bb, relu);
    store(C + 3 * ldc + 48, m, c33, acc, bb, relu);
    store(C + 4 * ldc + 48, m, c43, acc, bb, relu);
  }
}
void kernel_6x1(int K, const float* A, std::ptrdiff_t sai, std::ptrdiff_t sap, const float* B,
                std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc, __mmask16 tail, bool acc,
                const float* bias, bool relu) {
  __m512 c00 = _mm512_setzero_ps();
  __m512 c10 = _mm512_setzero_ps();
  __m512 c20 = _mm512_setzero_ps();
  __m512 c30 = _mm512_setzero_ps();
  __m512 c40 = _mm512_setzero_ps();
  __m512 c50 = _mm512_setzero_ps();
  for (int p = 0; p < K; ++p) {
    const float* b = B + p * ldb;
    const __m512 b0 = _mm512_maskz_loadu_ps(tail, b + 0);
    const float* a = A + p * sap;
    { const __m512 x = _mm512_set1_ps(a[0]);
      c00 = _mm512_fmadd_ps(x, b0, c00); }
    { const __m512 x = _mm512_set1_ps(a[1 * sai]);
      c10 = _mm512_fmadd_ps(x, b0, c10); }
    { const __m512 x = _mm512_set1_ps(a[2 * sai]);
      c20 = _mm512_fmadd_ps(x, b0, c20); }
    { const __m512 x = _mm512_set1_ps(a[3 * sai]);
      c30 = _mm512_fmadd_ps(x, b0, c30); }
    { const __m512 x = _mm512_set1_ps(a[4 * sai]);
      c40 = _mm512_fmadd_ps(x, b0, c40); }
    { const __m512 x = _mm512_set1_ps(a[5 * sai]);
      c50 = _mm512_fmadd_ps(x, b0, c50); }
  }
  const __m512 zero = _mm512_setzero_ps();
  { const __mmask16 m = tail;
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 0) : zero;
    store(C + 0 * ldc + 0, m, c00, acc, bb, relu);
    store(C + 1 * ldc + 0, m, c10, acc, bb, relu);
    store(C + 2 * ldc + 0, m, c20, acc, bb, relu);
    store(C + 3 * ldc + 0, m, c30, acc, bb, relu);
    store(C + 4 * ldc + 0, m, c40, acc, bb, relu);
    store(C + 5 * ldc + 0, m, c50, acc, bb, relu);
  }
}
void kernel_6x2(int K, const float* A, std::ptrdiff_t sai, std::ptrdiff_t sap, const float* B,
                std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc, __mmask16 tail, bool acc,
                const float* bias, bool relu) {
  __m512 c00 = _mm512_setzero_ps(); __m512 c01 = _mm512_setzero_ps();
  __m512 c10 = _mm512_setzero_ps(); __m512 c11 = _mm512_setzero_ps();
  __m512 c20 = _mm512_setzero_ps(); __m512 c21 = _mm512_setzero_ps();
  __m512 c30 = _mm512_setzero_ps(); __m512 c31 = _mm512_setzero_ps();
  __m512 c40 = _mm512_setzero_ps(); __m512 c41 = _mm512_setzero_ps();
  __m512 c50 = _mm512_setzero_ps(); __m512 c51 = _mm512_setzero_ps();
  for (int p = 0; p < K; ++p) {
    const float* b = B + p * ldb;
    const __m512 b0 = _mm512_loadu_ps(b + 0);
    const __m512 b1 = _mm512_maskz_loadu_ps(tail, b + 16);
    const float* a = A + p * sap;
    { const __m512 x = _mm512_set1_ps(a[0]);
      c00 = _mm512_fmadd_ps(x, b0, c00); c01 = _mm512_fmadd_ps(x, b1, c01); }
    { const __m512 x = _mm512_set1_ps(a[1 * sai]);
      c10 = _mm512_fmadd_ps(x, b0, c10); c11 = _mm512_fmadd_ps(x, b1, c11); }
    { const __m512 x = _mm512_set1_ps(a[2 * sai]);
      c20 = _mm512_fmadd_ps(x, b0, c20); c21 = _mm512_fmadd_ps(x, b1, c21); }
    { const __m512 x = _mm512_set1_ps(a[3 * sai]);
      c30 = _mm512_fmadd_ps(x, b0, c30); c31 = _mm512_fmadd_ps(x, b1, c31); }
    { const __m512 x = _mm512_set1_ps(a[4 * sai]);
      c40 = _mm512_fmadd_ps(x, b0, c40); c41 = _mm512_fmadd_ps(x, b1, c41); }
    { const __m512 x = _mm512_set1_ps(a[5 * sai]);
      c50 = _mm512_fmadd_ps(x, b0, c50); c51 = _mm512_fmadd_ps(x, b1, c51); }
  }
  const __m512 zero = _mm512_setzero_ps();
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 0) : zero;
    store(C + 0 * ldc + 0, m, c00, acc, bb, relu);
    store(C + 1 * ldc + 0, m, c10, acc, bb, relu);
    store(C + 2 * ldc + 0, m, c20, acc, bb, relu);
    store(C + 3 * ldc + 0, m, c30, acc, bb, relu);
    store(C + 4 * ldc + 0, m, c40, acc, bb, relu);
    store(C + 5 * ldc + 0, m, c50, acc, bb, relu);
  }
  { const __mmask16 m = tail;
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 16) : zero;
    store(C + 0 * ldc + 16, m, c01, acc, bb, relu);
    store(C + 1 * ldc + 16, m, c11, acc, bb, relu);
    store(C + 2 * ldc + 16, m, c21, acc, bb, relu);
    store(C + 3 * ldc + 16, m, c31, acc, bb, relu);
    store(C + 4 * ldc + 16, m, c41, acc, bb, relu);
    store(C + 5 * ldc + 16, m, c51, acc, bb, relu);
  }
}
void kernel_6x3(int K, const float* A, std::ptrdiff_t sai, std::ptrdiff_t sap, const float* B,
                std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc, __mmask16 tail, bool acc,
                const float* bias, bool relu) {
  __m512 c00 = _mm512_setzero_ps(); __m512 c01 = _mm512_setzero_ps(); __m512 c02 = _mm512_setzero_ps();
  __m512 c10 = _mm512_setzero_ps(); __m512 c11 = _mm512_setzero_ps(); __m512 c12 = _mm512_setzero_ps();
  __m512 c20 = _mm512_setzero_ps(); __m512 c21 = _mm512_setzero_ps(); __m512 c22 = _mm512_setzero_ps();
  __m512 c30 = _mm512_setzero_ps(); __m512 c31 = _mm512_setzero_ps(); __m512 c32 = _mm512_setzero_ps();
  __m512 c40 = _mm512_setzero_ps(); __m512 c41 = _mm512_setzero_ps(); __m512 c42 = _mm512_setzero_ps();
  __m512 c50 = _mm512_setzero_ps(); __m512 c51 = _mm512_setzero_ps(); __m512 c52 = _mm512_setzero_ps();
  for (int p = 0; p < K; ++p) {
    const float* b = B + p * ldb;
    const __m512 b0 = _mm512_loadu_ps(b + 0);
    const __m512 b1 = _mm512_loadu_ps(b + 16);
    const __m512 b2 = _mm512_maskz_loadu_ps(tail, b + 32);
    const float* a = A + p * sap;
    { const __m512 x = _mm512_set1_ps(a[0]);
      c00 = _mm512_fmadd_ps(x, b0, c00); c01 = _mm512_fmadd_ps(x, b1, c01); c02 = _mm512_fmadd_ps(x, b2, c02); }
    { const __m512 x = _mm512_set1_ps(a[1 * sai]);
      c10 = _mm512_fmadd_ps(x, b0, c10); c11 = _mm512_fmadd_ps(x, b1, c11); c12 = _mm512_fmadd_ps(x, b2, c12); }
    { const __m512 x = _mm512_set1_ps(a[2 * sai]);
      c20 = _mm512_fmadd_ps(x, b0, c20); c21 = _mm512_fmadd_ps(x, b1, c21); c22 = _mm512_fmadd_ps(x, b2, c22); }
    { const __m512 x = _mm512_set1_ps(a[3 * sai]);
      c30 = _mm512_fmadd_ps(x, b0, c30); c31 = _mm512_fmadd_ps(x, b1, c31); c32 = _mm512_fmadd_ps(x, b2, c32); }
    { const __m512 x = _mm512_set1_ps(a[4 * sai]);
      c40 = _mm512_fmadd_ps(x, b0, c40); c41 = _mm512_fmadd_ps(x, b1, c41); c42 = _mm512_fmadd_ps(x, b2, c42); }
    { const __m512 x = _mm512_set1_ps(a[5 * sai]);
      c50 = _mm512_fmadd_ps(x, b0, c50); c51 = _mm512_fmadd_ps(x, b1, c51); c52 = _mm512_fmadd_ps(x, b2, c52); }
  }
  const __m512 zero = _mm512_setzero_ps();
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 0) : zero;
    store(C + 0 * ldc + 0, m, c00, acc, bb, relu);
    store(C + 1 * ldc + 0, m, c10, acc, bb, relu);
    store(C + 2 * ldc + 0, m, c20, acc, bb, relu);
    store(C + 3 * ldc + 0, m, c30, acc, bb, relu);
    store(C + 4 * ldc + 0, m, c40, acc, bb, relu);
    store(C + 5 * ldc + 0, m, c50, acc, bb, relu);
  }
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 16) : zero;
    store(C + 0 * ldc + 16, m, c01, acc, bb, relu);
    store(C + 1 * ldc + 16, m, c11, acc, bb, relu);
    store(C + 2 * ldc + 16, m, c21, acc, bb, relu);
    store(C + 3 * ldc + 16, m, c31, acc, bb, relu);
    store(C + 4 * ldc + 16, m, c41, acc, bb, relu);
    store(C + 5 * ldc + 16, m, c51, acc, bb, relu);
  }
  { const __mmask16 m = tail;
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 32) : zero;
    store(C + 0 * ldc + 32, m, c02, acc, bb, relu);
    store(C + 1 * ldc + 32, m, c12, acc, bb, relu);
    store(C + 2 * ldc + 32, m, c22, acc, bb, relu);
    store(C + 3 * ldc + 32, m, c32, acc, bb, relu);
    store(C + 4 * ldc + 32, m, c42, acc, bb, relu);
    store(C + 5 * ldc + 32, m, c52, acc, bb, relu);
  }
}
void kernel_6x4(int K, const float* A, std::ptrdiff_t sai, std::ptrdiff_t sap, const float* B,
                std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc, __mmask16 tail, bool acc,
                const float* bias, bool relu) {
  __m512 c00 = _mm512_setzero_ps(); __m512 c01 = _mm512_setzero_ps(); __m512 c02 = _mm512_setzero_ps(); __m512 c03 = _mm512_setzero_ps();
  __m512 c10 = _mm512_setzero_ps(); __m512 c11 = _mm512_setzero_ps(); __m512 c12 = _mm512_setzero_ps(); __m512 c13 = _mm512_setzero_ps();
  __m512 c20 = _mm512_setzero_ps(); __m512 c21 = _mm512_setzero_ps(); __m512 c22 = _mm512_setzero_ps(); __m512 c23 = _mm512_setzero_ps();
  __m512 c30 = _mm512_setzero_ps(); __m512 c31 = _mm512_setzero_ps(); __m512 c32 = _mm512_setzero_ps(); __m512 c33 = _mm512_setzero_ps();
  __m512 c40 = _mm512_setzero_ps(); __m512 c41 = _mm512_setzero_ps(); __m512 c42 = _mm512_setzero_ps(); __m512 c43 = _mm512_setzero_ps();
  __m512 c50 = _mm512_setzero_ps(); __m512 c51 = _mm512_setzero_ps(); __m512 c52 = _mm512_setzero_ps(); __m512 c53 = _mm512_setzero_ps();
  for (int p = 0; p < K; ++p) {
    const float* b = B + p * ldb;
    const __m512 b0 = _mm512_loadu_ps(b + 0);
    const __m512 b1 = _mm512_loadu_ps(b + 16);
    const __m512 b2 = _mm512_loadu_ps(b + 32);
    const __m512 b3 = _mm512_maskz_loadu_ps(tail, b + 48);
    const float* a = A + p * sap;
    { const __m512 x = _mm512_set1_ps(a[0]);
      c00 = _mm512_fmadd_ps(x, b0, c00); c01 = _mm512_fmadd_ps(x, b1, c01); c02 = _mm512_fmadd_ps(x, b2, c02); c03 = _mm512_fmadd_ps(x, b3, c03); }
    { const __m512 x = _mm512_set1_ps(a[1 * sai]);
      c10 = _mm512_fmadd_ps(x, b0, c10); c11 = _mm512_fmadd_ps(x, b1, c11); c12 = _mm512_fmadd_ps(x, b2, c12); c13 = _mm512_fmadd_ps(x, b3, c13); }
    { const __m512 x = _mm512_set1_ps(a[2 * sai]);
      c20 = _mm512_fmadd_ps(x, b0, c20); c21 = _mm512_fmadd_ps(x, b1, c21); c22 = _mm512_fmadd_ps(x, b2, c22); c23 = _mm512_fmadd_ps(x, b3, c23); }
    { const __m512 x = _mm512_set1_ps(a[3 * sai]);
      c30 = _mm512_fmadd_ps(x, b0, c30); c31 = _mm512_fmadd_ps(x, b1, c31); c32 = _mm512_fmadd_ps(x, b2, c32); c33 = _mm512_fmadd_ps(x, b3, c33); }
    { const __m512 x = _mm512_set1_ps(a[4 * sai]);
      c40 = _mm512_fmadd_ps(x, b0, c40); c41 = _mm512_fmadd_ps(x, b1, c41); c42 = _mm512_fmadd_ps(x, b2, c42); c43 = _mm512_fmadd_ps(x, b3, c43); }
    { const __m512 x = _mm512_set1_ps(a[5 * sai]);
      c50 = _mm512_fmadd_ps(x, b0, c50); c51 = _mm512_fmadd_ps(x, b1, c51); c52 = _mm512_fmadd_ps(x, b2, c52); c53 = _mm512_fmadd_ps(x, b3, c53); }
  }
  const __m512 zero = _mm512_setzero_ps();
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 0) : zero;
    store(C + 0 * ldc + 0, m, c00, acc, bb, relu);
    store(C + 1 * ldc + 0, m, c10, acc, bb, relu);
    store(C + 2 * ldc + 0, m, c20, acc, bb, relu);
    store(C + 3 * ldc + 0, m, c30, acc, bb, relu);
    store(C + 4 * ldc + 0, m, c40, acc, bb, relu);
    store(C + 5 * ldc + 0, m, c50, acc, bb, relu);
  }
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 16) : zero;
    store(C + 0 * ldc + 16, m, c01, acc, bb, relu);
    store(C + 1 * ldc + 16, m, c11, acc, bb, relu);
    store(C + 2 * ldc + 16, m, c21, acc, bb, relu);
    store(C + 3 * ldc + 16, m, c31, acc, bb, relu);
    store(C + 4 * ldc + 16, m, c41, acc, bb, relu);
    store(C + 5 * ldc + 16, m, c51, acc, bb, relu);
  }
  { const __mmask16 m = static_cast<__mmask16>(0xFFFF);
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 32) : zero;
    store(C + 0 * ldc + 32, m, c02, acc, bb, relu);
    store(C + 1 * ldc + 32, m, c12, acc, bb, relu);
    store(C + 2 * ldc + 32, m, c22, acc, bb, relu);
    store(C + 3 * ldc + 32, m, c32, acc, bb, relu);
    store(C + 4 * ldc + 32, m, c42, acc, bb, relu);
    store(C + 5 * ldc + 32, m, c52, acc, bb, relu);
  }
  { const __mmask16 m = tail;
    const __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 48) : zero;
    store(C + 0 * ldc + 48, m, c03, acc, bb, relu);
    store(C + 1 * ldc + 48, m, c13, acc, bb, relu);
    store(C + 2 * ldc + 48, m, c23, acc, bb, relu);
    store(C + 3 * ldc + 48, m, c33, acc, bb, relu);
    store(C + 4 * ldc + 48, m, c43, acc, bb, relu);
    store(C + 5 * ldc + 48, m, c53, acc, bb, relu);
  }
}

using Kernel = void (*)(int, const float*, std::ptrdiff_t, std::ptrdiff_t, const float*,
                        std::ptrdiff_t, float*, std::ptrdiff_t, __mmask16, bool, const float*, bool);
constexpr Kernel kTable[6][4] = {
    {kernel_1x1, kernel_1x2, kernel_1x3, kernel_1x4},
    {kernel_2x1, kernel_2x2, kernel_2x3, kernel_2x4},
    {kernel_3x1, kernel_3x2, kernel_3x3, kernel_3x4},
    {kernel_4x1, kernel_4x2, kernel_4x3, kernel_4x4},
    {kernel_5x1, kernel_5x2, kernel_5x3, kernel_5x4},
    {kernel_6x1, kernel_6x2, kernel_6x3, kernel_6x4},
};
// clang-format on

constexpr int kMr = 6;

void gemm_avx512(int M, int N, int K, const float* A, std::ptrdiff_t sai, std::ptrdiff_t sap,
                 const float* B, std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc, bool acc,
                 GemmEpilogue ep) {
  const float* bias = static_cast<const float*>(ep.bias);
  if (K == 0) {
    if (acc) return;
    for (int i = 0; i < M; ++i)
      for (int j = 0; j < N; ++j) {
        float v = bias ? bias[j] : 0.0f;
        C[i * ldc + j] = ep.relu ? std::max(v, 0.0f) : v;
      }
    return;
  }
  // Narrow C with A' given as a transpose (sai == 1, e.g. dW = X^T G for a 5-wide layer): a
  // 1-vector tile is bound by broadcasts, so compute C^T = B^T A'^T (A'^T is row-major) with full
  // 64-wide tiles into stack scratch and transpose it into C.
  constexpr int kMaxScratch = 16 * 512;
  if (N <= 16 && sai == 1 && M >= 32 && M * N <= kMaxScratch) {
    alignas(64) float ct[kMaxScratch];
    gemm_avx512(N, M, K, B, 1, ldb, A, sap, ct, M, false, GemmEpilogue{});
    for (int i = 0; i < M; ++i)
      for (int j = 0; j < N; ++j) {
        float v = ct[j * M + i];
        if (acc) {
          C[i * ldc + j] += v;
        } else {
          v += bias ? bias[j] : 0.0f;
          C[i * ldc + j] = ep.relu ? std::max(v, 0.0f) : v;
        }
      }
    return;
  }
  for (int j0 = 0; j0 < N; j0 += 64) {
    const int nj = std::min(64, N - j0);
    const int nv = (nj + 15) / 16;
    const int rem = nj - 16 * (nv - 1);
    const __mmask16 tail = static_cast<__mmask16>((1u << rem) - 1u);
    const float* Bj = B + j0;
    const float* bj = bias ? bias + j0 : nullptr;
    int i0 = 0;
    for (; i0 + kMr <= M; i0 += kMr)
      kTable[kMr - 1][nv - 1](K, A + i0 * sai, sai, sap, Bj, ldb, C + i0 * ldc + j0, ldc, tail, acc,
                              bj, ep.relu);
    if (i0 < M)
      kTable[M - i0 - 1][nv - 1](K, A + i0 * sai, sai, sap, Bj, ldb, C + i0 * ldc + j0, ldc, tail,
                                 acc, bj, ep.relu);
  }
}
#endif

}  // namespace

template <class T>
void gemm(int M, int N, int K, const T* A, std::ptrdiff_t sai, std::ptrdiff_t sap, const T* B,
          std::ptrdiff_t ldb, T* C, std::ptrdiff_t ldc, bool accumulate, GemmEpilogue ep) {
  if (M == 0 || N == 0) return;
#if defined(__AVX512F__)
  if constexpr (std::is_same_v<T, float>) {
    gemm_avx512(M, N, K, A, sai, sap, B, ldb, C, ldc, accumulate, ep);
    return;
  }
#endif
  gemm_eigen<T>(M, N, K, A, sai, sap, B, ldb, C, ldc, accumulate, ep);
}

template void gemm<float>(int, int, int, const float*, std::ptrdiff_t, std::ptrdiff_t, const float*,
                          std::ptrdiff_t, float*, std::ptrdiff_t, bool, GemmEpilogue);
template void gemm<double>(int, int, int, const double*, std::ptrdiff_t, std::ptrdiff_t,
                           const double*, std::ptrdiff_t, double*, std::ptrdiff_t, bool,
                           GemmEpilogue);

}  // namespace mf::nn
