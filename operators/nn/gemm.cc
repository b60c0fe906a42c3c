#include "operators/nn/gemm.h"

#include <Eigen/Core>
#include <algorithm>
#include <cstring>
#include <type_traits>

#include "operators/nn/gemm_kernels.h"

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

}  // namespace

template <class T>
void gemm(int M, int N, int K, const T* A, std::ptrdiff_t sai, std::ptrdiff_t sap, const T* B,
          std::ptrdiff_t ldb, T* C, std::ptrdiff_t ldc, bool accumulate, GemmEpilogue ep) {
  if (M == 0 || N == 0) return;
  if constexpr (std::is_same_v<T, float>) {
    kernels::gemm_f32(M, N, K, A, sai, sap, B, ldb, C, ldc, accumulate,
                      static_cast<const float*>(ep.bias), ep.relu);
    return;
  }
  gemm_eigen<T>(M, N, K, A, sai, sap, B, ldb, C, ldc, accumulate, ep);
}

template void gemm<float>(int, int, int, const float*, std::ptrdiff_t, std::ptrdiff_t, const float*,
                          std::ptrdiff_t, float*, std::ptrdiff_t, bool, GemmEpilogue);
template void gemm<double>(int, int, int, const double*, std::ptrdiff_t, std::ptrdiff_t,
                           const double*, std::ptrdiff_t, double*, std::ptrdiff_t, bool,
                           GemmEpilogue);

}  // namespace mf::nn
