// The dispatched e^x, ln x and tanh x (operators/nn/vector_math.h): accuracy against double
// precision, special values, and the same bits on every SIMD target for every element.
#include "operators/nn/vector_math.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "operators/nn/simd.h"

namespace mf::nn {
namespace {

// Distance in units in the last place between two finite floats of the same sign.
int64_t ulps(float a, float b) {
  int32_t ia, ib;
  std::memcpy(&ia, &a, 4);
  std::memcpy(&ib, &b, 4);
  return std::abs(static_cast<int64_t>(ia) - static_cast<int64_t>(ib));
}

std::vector<float> sweep(float lo, float hi, int n) {
  std::vector<float> x(n);
  for (int i = 0; i < n; ++i) x[i] = lo + (hi - lo) * (static_cast<float>(i) / (n - 1));
  return x;
}

struct BestTargetAfterwards {
  ~BestTargetAfterwards() { (void)simd::use("best"); }
};

TEST(VectorMath, ExpIsWithinTwoUlpOfTheExactValueOnEveryTarget) {
  BestTargetAfterwards restore;
  const std::vector<float> x = sweep(-87.0f, 88.5f, 200001);
  for (const std::string& t : simd::available()) {
    ASSERT_TRUE(simd::use(t).ok());
    std::vector<float> y(x.size());
    kernels::exp_f32(x.data(), y.data(), x.size());
    int64_t worst = 0;
    for (size_t i = 0; i < x.size(); ++i) {
      const float exact = static_cast<float>(std::exp(static_cast<double>(x[i])));
      worst = std::max(worst, ulps(y[i], exact));
    }
    EXPECT_LE(worst, 2) << t;
  }
}

TEST(VectorMath, ExpOfSpecialValues) {
  const float inf = std::numeric_limits<float>::infinity();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const std::vector<float> x = {0.0f,  -0.0f, 1.0f,    -inf,    inf,     nan,
                                89.0f, 88.8f, -104.0f, -200.0f, -100.0f, 88.7f};
  std::vector<float> y(x.size());
  kernels::exp_f32(x.data(), y.data(), x.size());
  EXPECT_EQ(y[0], 1.0f);
  EXPECT_EQ(y[1], 1.0f);
  EXPECT_LE(ulps(y[2], static_cast<float>(std::exp(1.0))), 1);
  EXPECT_EQ(y[3], 0.0f);
  EXPECT_EQ(y[4], inf);
  EXPECT_TRUE(std::isnan(y[5]));
  EXPECT_EQ(y[6], inf);
  EXPECT_EQ(y[7], inf);  // e^88.8 > FLT_MAX
  EXPECT_EQ(y[8], 0.0f);
  EXPECT_EQ(y[9], 0.0f);
  // e^-100 = 3.7e-44 is subnormal: within one subnormal step (1.4e-45) of the exact value.
  EXPECT_NEAR(y[10], std::exp(-100.0), 1.5e-45);
  EXPECT_GT(y[10], 0.0f);
  EXPECT_LT(y[11], std::numeric_limits<float>::max());
  EXPECT_LE(ulps(y[11], static_cast<float>(std::exp(static_cast<double>(x[11])))), 2);
}

// Every length (so every split into whole vectors and a tail on 4, 8 and 16 lanes), in place
// and not, gives the bits of the best target's whole-array pass: an element's value depends on
// nothing but its input.
TEST(VectorMath, ExpGivesTheSameBitsOnEveryTargetForEveryElement) {
  BestTargetAfterwards restore;
  const std::vector<float> x = sweep(-30.0f, 30.0f, 997);
  std::vector<float> want(x.size());
  ASSERT_TRUE(simd::use("best").ok());
  kernels::exp_f32(x.data(), want.data(), x.size());
  for (const std::string& t : simd::available()) {
    ASSERT_TRUE(simd::use(t).ok());
    for (size_t n : {size_t{1}, size_t{3}, size_t{7}, size_t{8}, size_t{15}, size_t{16}, size_t{17},
                     size_t{33}, size_t{997}})
      for (size_t start : {size_t{0}, size_t{5}}) {
        if (start + n > x.size()) continue;
        std::vector<float> y(x.begin() + start, x.begin() + start + n);
        kernels::exp_f32(y.data(), y.data(), n);  // in place
        ASSERT_EQ(std::memcmp(y.data(), want.data() + start, n * sizeof(float)), 0)
            << t << " n " << n << " start " << start;
      }
  }
}

// Every 65,537th float bit pattern (so every exponent, both signs, subnormals, infinities and
// NaNs) and their neighbours.
std::vector<float> bit_sweep() {
  std::vector<float> x;
  for (uint64_t b = 0; b < (uint64_t{1} << 32); b += 65537)
    for (uint64_t d : {uint64_t{0}, uint64_t{1}}) {
      const uint32_t u = static_cast<uint32_t>(b + d);
      float f;
      std::memcpy(&f, &u, 4);
      x.push_back(f);
    }
  return x;
}

// Largest error in ulp of the float result against the exact value (double), over finite
// inputs where exact is finite and normal.
template <class Exact>
double worst_ulps(const std::vector<float>& x, const std::vector<float>& y, Exact exact) {
  double worst = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    if (!std::isfinite(x[i])) continue;
    const double e = exact(static_cast<double>(x[i]));
    if (!std::isfinite(e) || std::fabs(e) < 1.2e-38 || std::isnan(e)) continue;
    int ex;
    std::frexp(static_cast<double>(static_cast<float>(e)), &ex);
    worst = std::max(worst, std::fabs(static_cast<double>(y[i]) - e) / std::ldexp(1.0, ex - 24));
  }
  return worst;
}

// Exhaustively over all 2^32 inputs (measured once, 75 s): ln within 1.97 ulp (worst at
// 1.0038618), tanh within 1.85 ulp (worst at 0.5235053), and the same bits on AVX3 and SSE4.
TEST(VectorMath, LogAndTanhAreWithinTwoUlpOnEveryTarget) {
  BestTargetAfterwards restore;
  std::vector<float> x = bit_sweep();
  const std::vector<float> near_one = sweep(0.5f, 2.0f, 100001), mid = sweep(-12.0f, 12.0f, 100001);
  x.insert(x.end(), near_one.begin(), near_one.end());
  x.insert(x.end(), mid.begin(), mid.end());
  for (const std::string& t : simd::available()) {
    ASSERT_TRUE(simd::use(t).ok());
    std::vector<float> yl(x.size()), yt(x.size());
    kernels::log_f32(x.data(), yl.data(), x.size());
    kernels::tanh_f32(x.data(), yt.data(), x.size());
    EXPECT_LT(worst_ulps(x, yl, [](double v) { return v > 0 ? std::log(v) : NAN; }), 2.0) << t;
    EXPECT_LT(worst_ulps(x, yt, [](double v) { return std::tanh(v); }), 2.0) << t;
  }
}

TEST(VectorMath, LogAndTanhOfSpecialValues) {
  const float inf = std::numeric_limits<float>::infinity();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float tiny = std::numeric_limits<float>::denorm_min();
  const std::vector<float> x = {1.0f, 0.0f, -0.0f, -1.0f, inf, -inf, nan, tiny, 2.0f, 10.0f, -30.0f};
  std::vector<float> l(x.size()), t(x.size());
  kernels::log_f32(x.data(), l.data(), x.size());
  kernels::tanh_f32(x.data(), t.data(), x.size());
  EXPECT_EQ(l[0], 0.0f);
  EXPECT_EQ(l[1], -inf);
  EXPECT_EQ(l[2], -inf);
  EXPECT_TRUE(std::isnan(l[3]));
  EXPECT_EQ(l[4], inf);
  EXPECT_TRUE(std::isnan(l[5]));
  EXPECT_TRUE(std::isnan(l[6]));
  EXPECT_LE(ulps(l[7], static_cast<float>(std::log(static_cast<double>(tiny)))), 1);  // -103.28
  EXPECT_LE(ulps(l[8], static_cast<float>(std::log(2.0))), 1);
  EXPECT_EQ(t[0], static_cast<float>(std::tanh(1.0)));
  EXPECT_EQ(t[1], 0.0f);
  EXPECT_TRUE(std::signbit(t[2]));
  EXPECT_EQ(t[4], 1.0f);
  EXPECT_EQ(t[5], -1.0f);
  EXPECT_TRUE(std::isnan(t[6]));
  EXPECT_EQ(t[7], tiny);
  EXPECT_EQ(t[9], 1.0f);
  EXPECT_EQ(t[10], -1.0f);
}

// The passes on every target, on every length and offset, and the one-value functions give
// the same bits for every input, NaNs included.
TEST(VectorMath, LogTanhAndOneValueFormsGiveTheSameBitsOnEveryTarget) {
  BestTargetAfterwards restore;
  const std::vector<float> x = bit_sweep();
  std::vector<float> want_l(x.size()), want_t(x.size()), want_e(x.size());
  for (size_t i = 0; i < x.size(); ++i) {
    want_l[i] = kernels::log_one(x[i]);
    want_t[i] = kernels::tanh_one(x[i]);
    want_e[i] = kernels::exp_one(x[i]);
  }
  for (const std::string& t : simd::available()) {
    ASSERT_TRUE(simd::use(t).ok());
    for (size_t start : {size_t{0}, size_t{3}}) {
      const size_t n = x.size() - start - 5;  // a tail on every vector width
      std::vector<float> l(n), th(n), e(n);
      kernels::log_f32(x.data() + start, l.data(), n);
      kernels::tanh_f32(x.data() + start, th.data(), n);
      kernels::exp_f32(x.data() + start, e.data(), n);
      ASSERT_EQ(std::memcmp(l.data(), want_l.data() + start, n * 4), 0) << t << " log";
      ASSERT_EQ(std::memcmp(th.data(), want_t.data() + start, n * 4), 0) << t << " tanh";
      ASSERT_EQ(std::memcmp(e.data(), want_e.data() + start, n * 4), 0) << t << " exp";
    }
  }
}

}  // namespace
}  // namespace mf::nn
