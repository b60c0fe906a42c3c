// The dispatched elementwise loops of the tape (operators/nn/elementwise_kernels.h): on every SIMD
// target, at every start offset and length (so every vector width has a tail), each gives the
// bits of the plain scalar formula, NaN, infinities and signed zeros included.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "base/counter_rng.h"
#include "operators/nn/elementwise_kernels.h"
#include "operators/nn/simd.h"

namespace mf::nn {
namespace {

struct BestTargetAfterwards {
  ~BestTargetAfterwards() { (void)simd::use("best"); }
};

// Values from a fixed stream, every seventh one special (NaN, +-inf, +-0, a subnormal).
template <class T>
std::vector<T> values(size_t n, uint64_t stream) {
  const rng::StreamKey key = rng::StreamKey::make(1234, stream, 0, 0);
  const T special[] = {std::numeric_limits<T>::quiet_NaN(),
                       std::numeric_limits<T>::infinity(),
                       -std::numeric_limits<T>::infinity(),
                       T(0),
                       -T(0),
                       std::numeric_limits<T>::denorm_min(),
                       T(1)};
  std::vector<T> v(n);
  for (size_t i = 0; i < n; ++i)
    v[i] = i % 7 == 3 ? special[(i / 7) % 7] : static_cast<T>(4.0 * key.uniform(i, 0, 0) - 2.0);
  return v;
}

// Bit for bit, except that any NaN matches any NaN: an addition may be commuted by the compiler
// on one target and not another, and x86 then passes on the other operand's NaN payload and sign
// (-NaN from inf - inf against +NaN). Every non-NaN value must have the same bits.
template <class T>
bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i) {
    if (std::isnan(a[i]) && std::isnan(b[i])) continue;
    if (std::memcmp(&a[i], &b[i], sizeof(T)) != 0) return false;
  }
  return true;
}

// Runs check(start, n) for offsets 0..3 and lengths 0..70 plus one long one, on every target.
template <class F>
void on_every_target_offset_and_length(F check) {
  BestTargetAfterwards restore;
  for (const std::string& t : simd::available()) {
    ASSERT_TRUE(simd::use(t).ok());
    for (size_t start = 0; start < 4; ++start)
      for (size_t n : {size_t{0}, size_t{1}, size_t{3}, size_t{7}, size_t{15}, size_t{16},
                       size_t{17}, size_t{31}, size_t{33}, size_t{64}, size_t{70}, size_t{1001}})
        check(t, start, n);
  }
}

template <class T>
void check_unary_backward_loops() {
  const std::vector<T> g0 = values<T>(1100, 1), y = values<T>(1100, 2);
  const T alpha = T(0.7);
  on_every_target_offset_and_length([&](const std::string& t, size_t s, size_t n) {
    auto run = [&](auto kernel, auto formula, const char* name) {
      std::vector<T> got(g0.begin() + s, g0.begin() + s + n), want = got;
      kernel(got.data(), y.data() + s, n);
      for (size_t i = 0; i < n; ++i) want[i] = formula(want[i], y[s + i]);
      EXPECT_TRUE(same_bits(got, want)) << name << " on " << t << ", start " << s << ", n " << n;
    };
    run([](T* g, const T* yv, size_t m) { kernels::relu_backward(g, yv, m); },
        [](T g, T yv) { return yv > T(0) ? g : T(0); }, "relu_backward");
    run([](T* g, const T* yv, size_t m) { kernels::tanh_backward(g, yv, m); },
        [](T g, T yv) { return g * (T(1) - yv * yv); }, "tanh_backward");
    run([](T* g, const T* yv, size_t m) { kernels::sigmoid_backward(g, yv, m); },
        [](T g, T yv) { return g * yv * (T(1) - yv); }, "sigmoid_backward");
    run([&](T* g, const T* yv, size_t m) { kernels::elu_backward(g, yv, m, alpha); },
        [&](T g, T yv) { return yv > T(0) ? g : g * (yv + alpha); }, "elu_backward");
    run([](T* g, const T* e, size_t m) { kernels::add_into(g, e, m); },
        [](T g, T e) { return g + e; }, "add_into");
    run([](T* g, const T*, size_t m) { kernels::relu(g, m); },
        [](T g, T) { return std::max(g, T(0)); }, "relu");
    run([](T* g, const T* e, size_t m) { kernels::add_scaled(g, e, T(-0.3), m); },
        [](T g, T e) { return g + e * T(-0.3); }, "add_scaled");
    run([](T* g, const T* e, size_t m) { kernels::assign_scaled(g, e, T(1.7), m); },
        [](T, T e) { return e * T(1.7); }, "assign_scaled");
  });
}

TEST(ElementwiseKernels, UnaryLoopsGiveTheScalarBitsOnEveryTargetFloat) {
  check_unary_backward_loops<float>();
}
TEST(ElementwiseKernels, UnaryLoopsGiveTheScalarBitsOnEveryTargetDouble) {
  check_unary_backward_loops<double>();
}

template <class T>
void check_row_loops() {
  const std::vector<T> g0 = values<T>(2600, 3), y = values<T>(2600, 4), b = values<T>(80, 5);
  BestTargetAfterwards restore;
  for (const std::string& t : simd::available()) {
    ASSERT_TRUE(simd::use(t).ok());
    for (int cols : {1, 5, 16, 17, 33, 64, 70})
      for (int rows : {0, 1, 2, 9, 31}) {
        const size_t n = static_cast<size_t>(rows) * cols;
        const std::string where =
            " on " + t + ", " + std::to_string(rows) + " x " + std::to_string(cols);
        for (bool accumulate : {false, true}) {
          std::vector<T> got(b.begin(), b.begin() + cols), want = got;
          kernels::col_sums(g0.data() + 1, rows, cols, got.data(), accumulate);
          if (!accumulate) std::fill(want.begin(), want.end(), T(0));
          for (int r = 0; r < rows; ++r)
            for (int c = 0; c < cols; ++c) want[c] += g0[1 + static_cast<size_t>(r) * cols + c];
          EXPECT_TRUE(same_bits(got, want)) << "col_sums" << where;
        }
        {
          std::vector<T> got(y.begin() + 2, y.begin() + 2 + n), want = got, got2 = got, want2 = got;
          kernels::bias_relu(got.data(), rows, cols, b.data());
          kernels::add_bias(got2.data(), rows, cols, b.data());
          for (size_t i = 0; i < n; ++i) {
            want[i] = std::max(want[i] + b[i % cols], T(0));
            want2[i] = want2[i] + b[i % cols];
          }
          EXPECT_TRUE(same_bits(got, want)) << "bias_relu" << where;
          EXPECT_TRUE(same_bits(got2, want2)) << "add_bias" << where;
        }
        {
          std::vector<T> got(g0.begin() + 3, g0.begin() + 3 + n), want = got;
          std::vector<T> gb(b.begin() + 1, b.begin() + 1 + cols), wb = gb;
          kernels::relu_backward_bias(got.data(), y.data(), rows, cols, gb.data());
          for (int r = 0; r < rows; ++r)
            for (int c = 0; c < cols; ++c) {
              const size_t i = static_cast<size_t>(r) * cols + c;
              want[i] = y[i] > T(0) ? want[i] : T(0);
              wb[c] += want[i];
            }
          EXPECT_TRUE(same_bits(got, want)) << "relu_backward_bias mask" << where;
          EXPECT_TRUE(same_bits(gb, wb)) << "relu_backward_bias bias" << where;
        }
        {  // a block of cols columns inside rows of width cols + 3 (destination) and + 5 (source)
          const size_t ld_g = cols + 3, ld_e = cols + 5;
          std::vector<T> got(g0.begin(), g0.begin() + rows * ld_g + 1), want = got;
          kernels::add_block(got.data() + 1, ld_g, y.data() + 2, ld_e, rows, cols);
          for (int r = 0; r < rows; ++r)
            for (int c = 0; c < cols; ++c) want[1 + r * ld_g + c] += y[2 + r * ld_e + c];
          EXPECT_TRUE(same_bits(got, want)) << "add_block" << where;
        }
        {  // rows scattered to and gathered from 4 segments (repeats, one segment never used)
          const int segs = 4;
          std::vector<int32_t> idx(static_cast<size_t>(rows));
          for (int r = 0; r < rows; ++r) idx[r] = (r * 5) % 3 == 0 ? 0 : (r % 3) + 1;
          std::vector<T> seg(g0.begin(), g0.begin() + segs * cols), want_seg = seg;
          kernels::scatter_add_rows(seg.data(), y.data(), idx.data(), rows, cols);
          for (int r = 0; r < rows; ++r)
            for (int c = 0; c < cols; ++c) want_seg[idx[r] * cols + c] += y[r * cols + c];
          EXPECT_TRUE(same_bits(seg, want_seg)) << "scatter_add_rows" << where;
          for (const T* scale : {static_cast<const T*>(nullptr), b.data() + 7}) {
            std::vector<T> got(y.begin() + 4, y.begin() + 4 + n), want = got;
            kernels::gather_add_rows(got.data(), g0.data(), idx.data(), scale, rows, cols);
            for (int r = 0; r < rows; ++r)
              for (int c = 0; c < cols; ++c)
                want[r * cols + c] +=
                    scale ? g0[idx[r] * cols + c] * scale[idx[r]] : g0[idx[r] * cols + c];
            EXPECT_TRUE(same_bits(got, want))
                << "gather_add_rows" << (scale ? " scaled" : "") << where;
          }
          std::vector<T> got(y.begin() + 5, y.begin() + 5 + n), want = got;
          kernels::scale_rows(got.data(), b.data() + 2, rows, cols);
          for (int r = 0; r < rows; ++r)
            for (int c = 0; c < cols; ++c) want[r * cols + c] *= b[2 + r];
          EXPECT_TRUE(same_bits(got, want)) << "scale_rows" << where;
        }
      }
  }
}

TEST(ElementwiseKernels, RowLoopsGiveTheScalarBitsOnEveryTargetFloat) {
  check_row_loops<float>();
}
TEST(ElementwiseKernels, RowLoopsGiveTheScalarBitsOnEveryTargetDouble) {
  check_row_loops<double>();
}

}  // namespace
}  // namespace mf::nn
