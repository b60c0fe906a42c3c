// The dispatched e^x (operators/nn/vector_math.h): accuracy against double precision, special
// values, and the same bits on every SIMD target for every element, whatever the length.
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

}  // namespace
}  // namespace mf::nn
