// Elementwise transcendental passes (e^x, ln x, tanh x) written once over Google Highway
// (vector_math.cc) and dispatched at run time like the GEMM: every SIMD target computes the same
// bits for every element (no split into vector and scalar elements, fused multiply-adds
// everywhere).
#pragma once

#include <cstddef>

namespace mf::nn::kernels {

// y[i] = e^x[i] for i < n (y may equal x). Within 2 ulp of the exact value; NaN stays NaN, the
// result overflows to +inf above ~88.72 and underflows through the subnormals to 0 below ~-103.9.
void exp_f32(const float* x, float* y, size_t n);

// y[i] = ln x[i]. Within 2 ulp; x < 0 and NaN give NaN, 0 gives -inf, +inf gives +inf;
// subnormals are exact inputs.
void log_f32(const float* x, float* y, size_t n);

// y[i] = tanh x[i]. Within 2 ulp; +-1 exactly from |x| = 9.02 on; NaN stays NaN.
void tanh_f32(const float* x, float* y, size_t n);

// One value, the same bits as an element of the passes above (a plain call, no dispatch):
// for the few scalar uses (a log-sum per row), not for loops over elements.
float exp_one(float x);
float log_one(float x);
float tanh_one(float x);

}  // namespace mf::nn::kernels
