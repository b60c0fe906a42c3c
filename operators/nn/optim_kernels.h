// The optimisers' per-parameter loops (optim_kernels.cc), dispatched to the best SIMD target at
// run time like the GEMM. Adam and Rmsprop (optim.h) compute the step's scalars and call these.
#pragma once

#include <cstddef>

namespace mf::nn::kernels {

// One Adam step's scalars (optim.cc says what each is).
template <class T>
struct AdamTerms {
  T grad_scale, step_size, inv_sqrt_bc2, b1, b2, one_b1, one_b2, eps, wd, decay;
  bool l2, decoupled;
};

// p, m, v updated in place from g, for n parameters.
void adam_update(const AdamTerms<float>& a, size_t n, float* p, const float* g, float* m, float* v);
void adam_update(const AdamTerms<double>& a, size_t n, double* p, const double* g, double* m,
                 double* v);

// One Rmsprop step's scalars; ga is read only when centered, buf only when momentum.
template <class T>
struct RmspropTerms {
  T grad_scale, a, one_a, eps, lr, wd, mu;
  bool centered, momentum;
};

// p, v (and ga, buf where used; else they may be null) updated in place from g.
void rmsprop_update(const RmspropTerms<float>& r, size_t n, float* p, const float* g, float* v,
                    float* ga, float* buf);
void rmsprop_update(const RmspropTerms<double>& r, size_t n, double* p, const double* g, double* v,
                    double* ga, double* buf);

}  // namespace mf::nn::kernels
