// Address-independent arithmetic: results depend only on the values and the element count,
// never on where the data lives. Eigen's vectorised loops peel scalar elements until the first
// aligned address, so a reduction (sum(), squaredNorm(), ...) over a Map adds in an order that
// depends on the pointer modulo 64, and an elementwise exp/tanh/log computes some elements with
// the scalar and others with the packet formula, again depending on the pointer. Every
// reduction and every vectorised transcendental pass of mf_nn goes through these helpers.
//
// sum_fixed: 16 lane partial sums; lane j adds elements 16 b + j of every full block b in
// order, then the tail elements 16 B + j (j < n mod 16); the lanes are combined by a fixed
// halving tree ((l0 + l8) + (l4 + l12)) ... . Written in plain C++ with fixed lanes, so the
// compiler's vectorisation (unaligned loads) cannot change the order.
//
// eigen_unary_fixed: applies an Eigen array expression to 64-byte-aligned data only (directly
// when the output is aligned, else through an aligned stack chunk), so element i always takes
// the packet path when i < P floor(n / P) and the scalar path otherwise, P being the build's
// packet size (16 floats with AVX-512, 8 with AVX2): fixed for one build, not across builds.
//
// exp_fixed, log_fixed, tanh_fixed, exp_scalar, log_scalar: float e^x, ln x, tanh x through the
// dispatched kernels of vector_math.h, one formula for every element on every target and in every
// build (Eigen's and glibc's forms differ between FMA and non-FMA code); double (the gradient
// checks) through Eigen and the standard library.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <type_traits>

#include "operators/nn/vector_math.h"

namespace mf::nn {

inline constexpr size_t kFixedLanes = 16;

// sum over i < n of term(i), in the fixed lane order above. term must be pure.
template <class T, class Term>
inline T sum_fixed_of(size_t n, Term term) {
  T acc[kFixedLanes] = {};
  size_t i = 0;
  for (; i + kFixedLanes <= n; i += kFixedLanes)
    for (size_t j = 0; j < kFixedLanes; ++j) acc[j] += term(i + j);
  for (size_t j = 0; i + j < n; ++j) acc[j] += term(i + j);
  for (size_t w = kFixedLanes / 2; w > 0; w /= 2)
    for (size_t j = 0; j < w; ++j) acc[j] += acc[j + w];
  return acc[0];
}

template <class T>
inline T sum_fixed(const T* x, size_t n) {
  return sum_fixed_of<T>(n, [x](size_t i) { return x[i]; });
}

// sum of (a[i] - b[i])^2.
template <class T>
inline T sum_sq_diff_fixed(const T* a, const T* b, size_t n) {
  return sum_fixed_of<T>(n, [a, b](size_t i) {
    const T d = a[i] - b[i];
    return d * d;
  });
}

// y[i] = f(x[i]) for an Eigen array functor f(ArrayMap) -> expression (e.g. exp, tanh); x may
// equal y. The Eigen pass always runs on a 64-byte-aligned destination, in chunks whose length
// is a multiple of 16, so the packet/scalar split is a function of i and n only.
template <class T, class F>
inline void eigen_unary_fixed(const T* x, T* y, size_t n, F f) {
  using A = Eigen::Array<T, Eigen::Dynamic, 1>;
  constexpr size_t kAlign = 64;
  if (reinterpret_cast<uintptr_t>(y) % kAlign == 0) {
    Eigen::Map<A, Eigen::Aligned64> ya(y, static_cast<Eigen::Index>(n));
    Eigen::Map<const A> xa(x, static_cast<Eigen::Index>(n));
    ya = f(xa);
    return;
  }
  constexpr size_t kChunk = 256;
  static_assert(kChunk % kFixedLanes == 0);
  alignas(kAlign) T buf[kChunk];
  for (size_t i = 0; i < n; i += kChunk) {
    const size_t m = std::min(kChunk, n - i);
    std::memcpy(buf, x + i, m * sizeof(T));
    Eigen::Map<A, Eigen::Aligned64> ba(buf, static_cast<Eigen::Index>(m));
    ba = f(Eigen::Map<const A, Eigen::Aligned64>(buf, static_cast<Eigen::Index>(m)));
    std::memcpy(y + i, buf, m * sizeof(T));
  }
}

// y[i] = e^x[i] (y may equal x). float: the dispatched kernel of vector_math.h, the same bits on
// every SIMD target and for every element (Eigen's exp differs between AVX2 and AVX-512 builds,
// and between its vector and scalar elements); double (gradient checks): Eigen.
template <class T>
inline void exp_fixed(const T* x, T* y, size_t n) {
  if constexpr (std::is_same_v<T, float>) {
    kernels::exp_f32(x, y, n);
  } else {
    eigen_unary_fixed(x, y, n, [](const auto& a) { return a.exp(); });
  }
}

template <class T>
inline void log_fixed(const T* x, T* y, size_t n) {
  if constexpr (std::is_same_v<T, float>) {
    kernels::log_f32(x, y, n);
  } else {
    eigen_unary_fixed(x, y, n, [](const auto& a) { return a.log(); });
  }
}

template <class T>
inline void tanh_fixed(const T* x, T* y, size_t n) {
  if constexpr (std::is_same_v<T, float>) {
    kernels::tanh_f32(x, y, n);
  } else {
    eigen_unary_fixed(x, y, n, [](const auto& a) { return a.tanh(); });
  }
}

// One value (a log-sum per row, not a loop over elements).
template <class T>
inline T log_scalar(T x) {
  if constexpr (std::is_same_v<T, float>) {
    return kernels::log_one(x);
  } else {
    return std::log(x);
  }
}

}  // namespace mf::nn
