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
void gemm_eigen(int M, int N, int K, const T* A, std::ptrdiff_t sai, std::ptrdiff_t sap,
                const T* B, std::ptrdiff_t ldb, T* C, std::ptrdiff_t ldc, bool accumulate,
                GemmEpilogue ep) {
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
using Kernel = void (*)(int, const float*, std::ptrdiff_t, std::ptrdiff_t, const float*,
                        std::ptrdiff_t, float*, std::ptrdiff_t, __mmask16, bool, const float*,
                        bool);

template <int MR, int NV>
void kernel(int K, const float* A, std::ptrdiff_t sai, std::ptrdiff_t sap, const float* B,
            std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc, __mmask16 tail, bool acc,
            const float* bias, bool relu) {
  __m512 c[MR][NV];
  for (int i = 0; i < MR; ++i)
    for (int v = 0; v < NV; ++v) c[i][v] = _mm512_setzero_ps();
  for (int p = 0; p < K; ++p) {
    const float* b = B + p * ldb;
    __m512 bv[NV];
    for (int v = 0; v < NV - 1; ++v) bv[v] = _mm512_loadu_ps(b + 16 * v);
    bv[NV - 1] = _mm512_maskz_loadu_ps(tail, b + 16 * (NV - 1));
    const float* a = A + p * sap;
    for (int i = 0; i < MR; ++i) {
      __m512 ai = _mm512_set1_ps(a[i * sai]);
      for (int v = 0; v < NV; ++v) c[i][v] = _mm512_fmadd_ps(ai, bv[v], c[i][v]);
    }
  }
  for (int v = 0; v < NV; ++v) {
    const __mmask16 m = v == NV - 1 ? tail : static_cast<__mmask16>(0xFFFF);
    __m512 bb = bias ? _mm512_maskz_loadu_ps(m, bias + 16 * v) : _mm512_setzero_ps();
    for (int i = 0; i < MR; ++i) {
      float* dst = C + i * ldc + 16 * v;
      __m512 r = c[i][v];
      if (acc) {
        r = _mm512_add_ps(r, _mm512_maskz_loadu_ps(m, dst));
      } else {
        if (bias) r = _mm512_add_ps(r, bb);
        if (relu) r = _mm512_max_ps(r, _mm512_setzero_ps());
      }
      _mm512_mask_storeu_ps(dst, m, r);
    }
  }
}

constexpr int kMr = 6;

template <int MR>
struct Row {
  static constexpr Kernel k[4] = {kernel<MR, 1>, kernel<MR, 2>, kernel<MR, 3>, kernel<MR, 4>};
};
constexpr const Kernel* kTable[kMr] = {Row<1>::k, Row<2>::k, Row<3>::k,
                                       Row<4>::k, Row<5>::k, Row<6>::k};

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
  for (int j0 = 0; j0 < N; j0 += 64) {
    const int nj = std::min(64, N - j0);
    const int nv = (nj + 15) / 16;
    const int rem = nj - 16 * (nv - 1);
    const __mmask16 tail = static_cast<__mmask16>((1u << rem) - 1u);
    const float* Bj = B + j0;
    const float* bj = bias ? bias + j0 : nullptr;
    int i0 = 0;
    for (; i0 + kMr <= M; i0 += kMr)
      kTable[kMr - 1][nv - 1](K, A + i0 * sai, sai, sap, Bj, ldb, C + i0 * ldc + j0, ldc, tail,
                              acc, bj, ep.relu);
    if (i0 < M)
      kTable[M - i0 - 1][nv - 1](K, A + i0 * sai, sai, sap, Bj, ldb, C + i0 * ldc + j0, ldc,
                                 tail, acc, bj, ep.relu);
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

template void gemm<float>(int, int, int, const float*, std::ptrdiff_t, std::ptrdiff_t,
                          const float*, std::ptrdiff_t, float*, std::ptrdiff_t, bool, GemmEpilogue);
template void gemm<double>(int, int, int, const double*, std::ptrdiff_t, std::ptrdiff_t,
                           const double*, std::ptrdiff_t, double*, std::ptrdiff_t, bool,
                           GemmEpilogue);

}  // namespace mf::nn
