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

// The FMA throughput probe (`marlflow bench nn`): `iters` iterations of the GEMM's inner
// operation on the current target (a fused multiply-add of full vectors; on targets without one,
// scalar std::fma) in independent chains, fma_probe_macs_per_iter() multiply-adds each. Returns
// a sum of the chains, to be consumed so that the work is not optimised away.
float fma_probe(int64_t iters, float x, float y);
int64_t fma_probe_macs_per_iter();

}  // namespace mf::nn::kernels
