// The Adam and Rmsprop update loops, compiled once per SIMD target (Highway's foreach_target,
// x86-64-v2 baseline like gemm_kernels.cc) and chosen at run time. Plain C++ that the compiler
// vectorises for each target: every operation is a correctly rounded IEEE one (+, -, *, /, sqrt),
// never contracted into FMA (-ffp-contract=off) and with no sum across lanes, so every target gives
// the bits of the scalar loop. A portable (-march=x86-64-v3) build used to leave this loop scalar:
// it took 7 % of a MAPPO training run against 1 % in the native build.
#include <cmath>
#include <cstddef>

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "operators/nn/optim_kernels.cc"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include "operators/nn/optim_kernels.h"

HWY_BEFORE_NAMESPACE();
namespace mf::nn::HWY_NAMESPACE {
namespace {

template <class T>
void adam_loop(const kernels::AdamTerms<T>& a, size_t n, T* __restrict p, const T* __restrict g,
               T* __restrict m, T* __restrict v) {
  for (size_t i = 0; i < n; ++i) {
    T gi = g[i] * a.grad_scale;
    if (a.l2) gi += a.wd * p[i];
    const T pi = a.decoupled ? p[i] * a.decay : p[i];
    const T mi = a.b1 * m[i] + a.one_b1 * gi;
    const T vi = a.b2 * v[i] + a.one_b2 * gi * gi;
    m[i] = mi;
    v[i] = vi;
    p[i] = pi - a.step_size * mi / (std::sqrt(vi) * a.inv_sqrt_bc2 + a.eps);
  }
}

template <class T>
void rmsprop_loop(const kernels::RmspropTerms<T>& r, size_t n, T* __restrict p,
                  const T* __restrict g, T* __restrict v, T* __restrict ga, T* __restrict buf) {
  for (size_t i = 0; i < n; ++i) {
    const T gi = g[i] * r.grad_scale + r.wd * p[i];
    const T vi = r.a * v[i] + r.one_a * gi * gi;
    v[i] = vi;
    T avg;
    if (r.centered) {
      const T gai = r.a * ga[i] + r.one_a * gi;
      ga[i] = gai;
      avg = std::sqrt(vi - gai * gai) + r.eps;
    } else {
      avg = std::sqrt(vi) + r.eps;
    }
    if (r.momentum) {
      const T b = r.mu * buf[i] + gi / avg;
      buf[i] = b;
      p[i] -= r.lr * b;
    } else {
      p[i] -= r.lr * gi / avg;
    }
  }
}

}  // namespace

void AdamF32(const kernels::AdamTerms<float>& a, size_t n, float* p, const float* g, float* m,
             float* v) {
  adam_loop(a, n, p, g, m, v);
}

void AdamF64(const kernels::AdamTerms<double>& a, size_t n, double* p, const double* g, double* m,
             double* v) {
  adam_loop(a, n, p, g, m, v);
}

void RmspropF32(const kernels::RmspropTerms<float>& r, size_t n, float* p, const float* g, float* v,
                float* ga, float* buf) {
  rmsprop_loop(r, n, p, g, v, ga, buf);
}

void RmspropF64(const kernels::RmspropTerms<double>& r, size_t n, double* p, const double* g,
                double* v, double* ga, double* buf) {
  rmsprop_loop(r, n, p, g, v, ga, buf);
}

}  // namespace mf::nn::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace mf::nn::kernels {

HWY_EXPORT(AdamF32);
HWY_EXPORT(AdamF64);
HWY_EXPORT(RmspropF32);
HWY_EXPORT(RmspropF64);

void adam_update(const AdamTerms<float>& a, size_t n, float* p, const float* g, float* m,
                 float* v) {
  HWY_DYNAMIC_DISPATCH(AdamF32)(a, n, p, g, m, v);
}

void adam_update(const AdamTerms<double>& a, size_t n, double* p, const double* g, double* m,
                 double* v) {
  HWY_DYNAMIC_DISPATCH(AdamF64)(a, n, p, g, m, v);
}

void rmsprop_update(const RmspropTerms<float>& r, size_t n, float* p, const float* g, float* v,
                    float* ga, float* buf) {
  HWY_DYNAMIC_DISPATCH(RmspropF32)(r, n, p, g, v, ga, buf);
}

void rmsprop_update(const RmspropTerms<double>& r, size_t n, double* p, const double* g, double* v,
                    double* ga, double* buf) {
  HWY_DYNAMIC_DISPATCH(RmspropF64)(r, n, p, g, v, ga, buf);
}

}  // namespace mf::nn::kernels
#endif  // HWY_ONCE
