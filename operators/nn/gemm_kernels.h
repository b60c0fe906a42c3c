// The run-time dispatched float GEMM kernel (gemm_kernels.cc) and the dispatch layer's target
// queries. Callers use gemm.h and simd.h; this header is their shared boundary.
#pragma once

#include <cstddef>
#include <cstdint>

namespace mf::nn::kernels {

// C (+)= A' B with the optional bias and ReLU epilogue, as gemm<float> in gemm.h.
void gemm_f32(int M, int N, int K, const float* A, std::ptrdiff_t sai, std::ptrdiff_t sap,
              const float* B, std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc, bool accumulate,
              const float* bias, bool relu);

// The Highway target (HWY_AVX3, HWY_AVX2, ...) the kernels dispatch to now.
int64_t chosen_target();
// Every target compiled into the kernels (a HWY_TARGETS bit set).
int64_t compiled_targets();

}  // namespace mf::nn::kernels
