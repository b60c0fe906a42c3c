// Small fused kernels shared by the tape and the forward-only module paths (internal). The
// transcendental activations run through exp_fixed and tanh_fixed, so their bits depend neither
// on the address of y nor on the SIMD target (see fixed_order.h); the other elementwise loops are
// dispatched like them (elementwise_kernels.h).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>

#include "operators/nn/elementwise_kernels.h"
#include "operators/nn/fixed_order.h"
#include "operators/nn/tape.h"

namespace mf::nn::kernels {

template <class T>
using Arr = Eigen::Map<Eigen::Array<T, Eigen::Dynamic, 1>>;

template <class T>
inline void apply_act(T* y, size_t n, Act act, T alpha) {
  switch (act) {
    case Act::kNone:
      break;
    case Act::kRelu:
      relu(y, n);
      break;
    case Act::kTanh:
      tanh_fixed(y, y, n);
      break;
    case Act::kSigmoid:  // 1 / (1 + e^-y)
      for (size_t i = 0; i < n; ++i) y[i] = -y[i];
      exp_fixed(y, y, n);
      for (size_t i = 0; i < n; ++i) y[i] = T(1) / (T(1) + y[i]);
      break;
    case Act::kElu: {  // y > 0 ? y : alpha (e^y - 1), e^y in chunks of stack scratch
      constexpr size_t kChunk = 256;
      T e[kChunk];
      for (size_t i0 = 0; i0 < n; i0 += kChunk) {
        const size_t m = std::min(kChunk, n - i0);
        exp_fixed(y + i0, e, m);
        for (size_t i = 0; i < m; ++i)
          y[i0 + i] = y[i0 + i] > T(0) ? y[i0 + i] : alpha * (e[i] - T(1));
      }
      break;
    }
  }
}

// g *= act'(x), written through the output y.
template <class T>
inline void act_backward(T* g, const T* y, size_t n, Act act, T alpha) {
  switch (act) {
    case Act::kNone:
      break;
    case Act::kRelu:
      relu_backward(g, y, n);
      break;
    case Act::kTanh:
      tanh_backward(g, y, n);
      break;
    case Act::kSigmoid:
      sigmoid_backward(g, y, n);
      break;
    case Act::kElu:
      elu_backward(g, y, n, alpha);
      break;
  }
}

// y = act(y + b) row by row (b may be null).
template <class T>
inline void bias_act(T* y, int rows, int cols, const T* b, Act act, T alpha) {
  if (b && act == Act::kRelu) {
    bias_relu(y, rows, cols, b);
    return;
  }
  if (b) add_bias(y, rows, cols, b);
  apply_act(y, static_cast<size_t>(rows) * cols, act, alpha);
}

// One row of layer normalisation, y = (x - mean) / sqrt(var + eps) * gamma + beta, summed in a
// fixed sequential order. Shared by the tape's layer_norm and LayerNorm::infer so the two agree
// bit for bit, whatever the address of x. gamma / beta may be null (1 / 0); xhat (the normalised
// row, for the backward pass) may be null. Returns 1 / sqrt(var + eps).
template <class T>
inline T layer_norm_row(const T* x, int C, T eps, const T* gamma, const T* beta, T* y, T* xhat) {
  T mu = 0;
  for (int c = 0; c < C; ++c) mu += x[c];
  mu /= T(C);
  T var = 0;
  for (int c = 0; c < C; ++c) var += (x[c] - mu) * (x[c] - mu);
  var /= T(C);
  const T rs = T(1) / std::sqrt(var + eps);
  for (int c = 0; c < C; ++c) {
    const T h = (x[c] - mu) * rs;
    if (xhat != nullptr) xhat[c] = h;
    y[c] = h * (gamma ? gamma[c] : T(1)) + (beta ? beta[c] : T(0));
  }
  return rs;
}

}  // namespace mf::nn::kernels
