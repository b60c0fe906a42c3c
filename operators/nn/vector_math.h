// Elementwise transcendental passes written once over Google Highway (vector_math.cc) and
// dispatched at run time like the GEMM: every SIMD target computes the same bits for every
// element (no split into vector and scalar elements, fused multiply-adds everywhere).
#pragma once

#include <cstddef>

namespace mf::nn::kernels {

// y[i] = e^x[i] for i < n (y may equal x). Within 2 ulp of the exact value; NaN stays NaN, the
// result overflows to +inf above ~88.72 and underflows through the subnormals to 0 below ~-103.9.
void exp_f32(const float* x, float* y, size_t n);

}  // namespace mf::nn::kernels
