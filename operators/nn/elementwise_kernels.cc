// The tape's elementwise loops (elementwise_kernels.h), compiled once per SIMD target (Highway's
// foreach_target, x86-64-v2 baseline like gemm_kernels.cc) and chosen at run time. Plain C++ that
// the compiler vectorises for each target, as in optim_kernels.cc: every operation is a correctly
// rounded IEEE one or a comparison, never contracted into FMA (-ffp-contract=off), and no sum runs
// across lanes, so every target gives the bits of the scalar loop. In a portable (x86-64-v2)
// build these loops, left in tape.cc, ran 4 floats at a time: the ReLU mask and bias gradient
// alone took 5 % of a GACRL run.
#include <algorithm>
#include <cstddef>
#include <cstdint>

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "operators/nn/elementwise_kernels.cc"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include "operators/nn/elementwise_kernels.h"

HWY_BEFORE_NAMESPACE();
namespace mf::nn::HWY_NAMESPACE {
namespace {

template <class T>
void add_into_loop(T* __restrict g, const T* __restrict e, size_t n) {
  for (size_t i = 0; i < n; ++i) g[i] += e[i];
}

template <class T>
void col_sums_loop(const T* __restrict g, int rows, int cols, T* __restrict gb, bool accumulate) {
  if (!accumulate) std::fill(gb, gb + cols, T(0));
  for (int r = 0; r < rows; ++r) {
    const T* __restrict gr = g + static_cast<size_t>(r) * cols;
    for (int c = 0; c < cols; ++c) gb[c] += gr[c];
  }
}

template <class T>
void bias_relu_loop(T* __restrict y, int rows, int cols, const T* __restrict b) {
  for (int r = 0; r < rows; ++r) {
    T* __restrict yr = y + static_cast<size_t>(r) * cols;
    for (int c = 0; c < cols; ++c) yr[c] = std::max(yr[c] + b[c], T(0));
  }
}

template <class T>
void add_bias_loop(T* __restrict y, int rows, int cols, const T* __restrict b) {
  for (int r = 0; r < rows; ++r) {
    T* __restrict yr = y + static_cast<size_t>(r) * cols;
    for (int c = 0; c < cols; ++c) yr[c] += b[c];
  }
}

template <class T>
void relu_loop(T* __restrict y, size_t n) {
  for (size_t i = 0; i < n; ++i) y[i] = std::max(y[i], T(0));
}

template <class T>
void relu_backward_loop(T* __restrict g, const T* __restrict y, size_t n) {
  for (size_t i = 0; i < n; ++i) g[i] = y[i] > T(0) ? g[i] : T(0);
}

template <class T>
void tanh_backward_loop(T* __restrict g, const T* __restrict y, size_t n) {
  for (size_t i = 0; i < n; ++i) g[i] = g[i] * (T(1) - y[i] * y[i]);
}

template <class T>
void sigmoid_backward_loop(T* __restrict g, const T* __restrict y, size_t n) {
  for (size_t i = 0; i < n; ++i) g[i] = g[i] * y[i] * (T(1) - y[i]);
}

template <class T>
void elu_backward_loop(T* __restrict g, const T* __restrict y, size_t n, T alpha) {
  for (size_t i = 0; i < n; ++i) g[i] = y[i] > T(0) ? g[i] : g[i] * (y[i] + alpha);
}

template <class T>
void relu_backward_bias_loop(T* __restrict g, const T* __restrict y, int rows, int cols,
                             T* __restrict gb) {
  for (int r = 0; r < rows; ++r) {
    T* __restrict gr = g + static_cast<size_t>(r) * cols;
    const T* __restrict yr = y + static_cast<size_t>(r) * cols;
    for (int c = 0; c < cols; ++c) {
      gr[c] = yr[c] > T(0) ? gr[c] : T(0);
      gb[c] += gr[c];
    }
  }
}

template <class T>
void add_scaled_loop(T* __restrict g, const T* __restrict e, T s, size_t n) {
  for (size_t i = 0; i < n; ++i) g[i] += e[i] * s;
}

template <class T>
void assign_scaled_loop(T* __restrict g, const T* __restrict e, T s, size_t n) {
  for (size_t i = 0; i < n; ++i) g[i] = e[i] * s;
}

template <class T>
void add_block_loop(T* __restrict g, size_t ld_g, const T* __restrict e, size_t ld_e, int rows,
                    int cols) {
  for (int r = 0; r < rows; ++r) {
    T* __restrict gr = g + static_cast<size_t>(r) * ld_g;
    const T* __restrict er = e + static_cast<size_t>(r) * ld_e;
    for (int c = 0; c < cols; ++c) gr[c] += er[c];
  }
}

template <class T>
void scatter_add_rows_loop(T* __restrict dst, const T* __restrict src, const int32_t* idx, int rows,
                           int cols) {
  for (int r = 0; r < rows; ++r) {
    T* __restrict d = dst + static_cast<size_t>(idx[r]) * cols;
    const T* __restrict s = src + static_cast<size_t>(r) * cols;
    for (int c = 0; c < cols; ++c) d[c] += s[c];
  }
}

template <class T>
void gather_add_rows_loop(T* __restrict dst, const T* __restrict src, const int32_t* idx,
                          const T* scale, int rows, int cols) {
  for (int r = 0; r < rows; ++r) {
    T* __restrict d = dst + static_cast<size_t>(r) * cols;
    const T* __restrict s = src + static_cast<size_t>(idx[r]) * cols;
    if (scale) {
      const T k = scale[idx[r]];
      for (int c = 0; c < cols; ++c) d[c] += s[c] * k;
    } else {
      for (int c = 0; c < cols; ++c) d[c] += s[c];
    }
  }
}

template <class T>
void scale_rows_loop(T* __restrict y, const T* __restrict s, int rows, int cols) {
  for (int r = 0; r < rows; ++r) {
    T* __restrict yr = y + static_cast<size_t>(r) * cols;
    const T k = s[r];
    for (int c = 0; c < cols; ++c) yr[c] *= k;
  }
}

}  // namespace

// One exported entry per loop and type (HWY_EXPORT needs distinct names).
#define MF_ELEMENTWISE_ENTRIES(T, S)                                                        \
  void AddInto##S(T* g, const T* e, size_t n) {                                             \
    add_into_loop(g, e, n);                                                                 \
  }                                                                                         \
  void ColSums##S(const T* g, int rows, int cols, T* gb, bool accumulate) {                 \
    col_sums_loop(g, rows, cols, gb, accumulate);                                           \
  }                                                                                         \
  void BiasRelu##S(T* y, int rows, int cols, const T* b) {                                  \
    bias_relu_loop(y, rows, cols, b);                                                       \
  }                                                                                         \
  void AddBias##S(T* y, int rows, int cols, const T* b) {                                   \
    add_bias_loop(y, rows, cols, b);                                                        \
  }                                                                                         \
  void Relu##S(T* y, size_t n) {                                                            \
    relu_loop(y, n);                                                                        \
  }                                                                                         \
  void ReluBackward##S(T* g, const T* y, size_t n) {                                        \
    relu_backward_loop(g, y, n);                                                            \
  }                                                                                         \
  void TanhBackward##S(T* g, const T* y, size_t n) {                                        \
    tanh_backward_loop(g, y, n);                                                            \
  }                                                                                         \
  void SigmoidBackward##S(T* g, const T* y, size_t n) {                                     \
    sigmoid_backward_loop(g, y, n);                                                         \
  }                                                                                         \
  void EluBackward##S(T* g, const T* y, size_t n, T alpha) {                                \
    elu_backward_loop(g, y, n, alpha);                                                      \
  }                                                                                         \
  void ReluBackwardBias##S(T* g, const T* y, int rows, int cols, T* gb) {                   \
    relu_backward_bias_loop(g, y, rows, cols, gb);                                          \
  }                                                                                         \
  void AddScaled##S(T* g, const T* e, T s, size_t n) {                                      \
    add_scaled_loop(g, e, s, n);                                                            \
  }                                                                                         \
  void AssignScaled##S(T* g, const T* e, T s, size_t n) {                                   \
    assign_scaled_loop(g, e, s, n);                                                         \
  }                                                                                         \
  void AddBlock##S(T* g, size_t ld_g, const T* e, size_t ld_e, int rows, int cols) {        \
    add_block_loop(g, ld_g, e, ld_e, rows, cols);                                           \
  }                                                                                         \
  void ScatterAddRows##S(T* dst, const T* src, const int32_t* idx, int rows, int cols) {    \
    scatter_add_rows_loop(dst, src, idx, rows, cols);                                       \
  }                                                                                         \
  void GatherAddRows##S(T* dst, const T* src, const int32_t* idx, const T* scale, int rows, \
                        int cols) {                                                         \
    gather_add_rows_loop(dst, src, idx, scale, rows, cols);                                 \
  }                                                                                         \
  void ScaleRows##S(T* y, const T* s, int rows, int cols) {                                 \
    scale_rows_loop(y, s, rows, cols);                                                      \
  }
MF_ELEMENTWISE_ENTRIES(float, F32)
MF_ELEMENTWISE_ENTRIES(double, F64)
#undef MF_ELEMENTWISE_ENTRIES

}  // namespace mf::nn::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace mf::nn::kernels {

#define MF_ELEMENTWISE_DISPATCH(T, S)                                                      \
  HWY_EXPORT(AddInto##S);                                                                  \
  void add_into(T* g, const T* e, size_t n) {                                              \
    HWY_DYNAMIC_DISPATCH(AddInto##S)(g, e, n);                                             \
  }                                                                                        \
  HWY_EXPORT(ColSums##S);                                                                  \
  void col_sums(const T* g, int rows, int cols, T* gb, bool accumulate) {                  \
    HWY_DYNAMIC_DISPATCH(ColSums##S)(g, rows, cols, gb, accumulate);                       \
  }                                                                                        \
  HWY_EXPORT(BiasRelu##S);                                                                 \
  void bias_relu(T* y, int rows, int cols, const T* b) {                                   \
    HWY_DYNAMIC_DISPATCH(BiasRelu##S)(y, rows, cols, b);                                   \
  }                                                                                        \
  HWY_EXPORT(AddBias##S);                                                                  \
  void add_bias(T* y, int rows, int cols, const T* b) {                                    \
    HWY_DYNAMIC_DISPATCH(AddBias##S)(y, rows, cols, b);                                    \
  }                                                                                        \
  HWY_EXPORT(Relu##S);                                                                     \
  void relu(T* y, size_t n) {                                                              \
    HWY_DYNAMIC_DISPATCH(Relu##S)(y, n);                                                   \
  }                                                                                        \
  HWY_EXPORT(ReluBackward##S);                                                             \
  void relu_backward(T* g, const T* y, size_t n) {                                         \
    HWY_DYNAMIC_DISPATCH(ReluBackward##S)(g, y, n);                                        \
  }                                                                                        \
  HWY_EXPORT(TanhBackward##S);                                                             \
  void tanh_backward(T* g, const T* y, size_t n) {                                         \
    HWY_DYNAMIC_DISPATCH(TanhBackward##S)(g, y, n);                                        \
  }                                                                                        \
  HWY_EXPORT(SigmoidBackward##S);                                                          \
  void sigmoid_backward(T* g, const T* y, size_t n) {                                      \
    HWY_DYNAMIC_DISPATCH(SigmoidBackward##S)(g, y, n);                                     \
  }                                                                                        \
  HWY_EXPORT(EluBackward##S);                                                              \
  void elu_backward(T* g, const T* y, size_t n, T alpha) {                                 \
    HWY_DYNAMIC_DISPATCH(EluBackward##S)(g, y, n, alpha);                                  \
  }                                                                                        \
  HWY_EXPORT(ReluBackwardBias##S);                                                         \
  void relu_backward_bias(T* g, const T* y, int rows, int cols, T* gb) {                   \
    HWY_DYNAMIC_DISPATCH(ReluBackwardBias##S)(g, y, rows, cols, gb);                       \
  }                                                                                        \
  HWY_EXPORT(AddScaled##S);                                                                \
  void add_scaled(T* g, const T* e, T s, size_t n) {                                       \
    HWY_DYNAMIC_DISPATCH(AddScaled##S)(g, e, s, n);                                        \
  }                                                                                        \
  HWY_EXPORT(AssignScaled##S);                                                             \
  void assign_scaled(T* g, const T* e, T s, size_t n) {                                    \
    HWY_DYNAMIC_DISPATCH(AssignScaled##S)(g, e, s, n);                                     \
  }                                                                                        \
  HWY_EXPORT(AddBlock##S);                                                                 \
  void add_block(T* g, size_t ld_g, const T* e, size_t ld_e, int rows, int cols) {         \
    HWY_DYNAMIC_DISPATCH(AddBlock##S)(g, ld_g, e, ld_e, rows, cols);                       \
  }                                                                                        \
  HWY_EXPORT(ScatterAddRows##S);                                                           \
  void scatter_add_rows(T* dst, const T* src, const int32_t* idx, int rows, int cols) {    \
    HWY_DYNAMIC_DISPATCH(ScatterAddRows##S)(dst, src, idx, rows, cols);                    \
  }                                                                                        \
  HWY_EXPORT(GatherAddRows##S);                                                            \
  void gather_add_rows(T* dst, const T* src, const int32_t* idx, const T* scale, int rows, \
                       int cols) {                                                         \
    HWY_DYNAMIC_DISPATCH(GatherAddRows##S)(dst, src, idx, scale, rows, cols);              \
  }                                                                                        \
  HWY_EXPORT(ScaleRows##S);                                                                \
  void scale_rows(T* y, const T* s, int rows, int cols) {                                  \
    HWY_DYNAMIC_DISPATCH(ScaleRows##S)(y, s, rows, cols);                                  \
  }
MF_ELEMENTWISE_DISPATCH(float, F32)
MF_ELEMENTWISE_DISPATCH(double, F64)
#undef MF_ELEMENTWISE_DISPATCH

}  // namespace mf::nn::kernels
#endif  // HWY_ONCE
