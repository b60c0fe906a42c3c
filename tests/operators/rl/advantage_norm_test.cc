#include "operators/rl/advantage_norm.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "base/counter_rng.h"

namespace mf::rl {
namespace {

std::vector<float> values(int n, uint64_t seed) {
  const auto key = rng::StreamKey::make(seed, rng::stream_id("test.adv"), 0, 0);
  std::vector<float> v(n);
  for (int i = 0; i < n; ++i) v[i] = static_cast<float>(3.0 + 4.0 * key.uniform(0, 0, i));
  return v;
}

TEST(AdvantageNorm, WholeBatchHasZeroMeanUnitPopulationStd) {
  auto a = values(301, 1);
  const auto orig = a;
  double m = 0.0, q = 0.0;
  for (float v : orig) m += v;
  m /= orig.size();
  for (float v : orig) q += (v - m) * (v - m);
  const double sd = std::sqrt(q / orig.size());
  const auto st = normalize_advantages(a.data(), 301);
  EXPECT_NEAR(st.mean, m, 1e-9);
  EXPECT_NEAR(st.stddev, sd, 1e-9);
  for (size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(a[i], (orig[i] - m) / (sd + 1e-8), 1e-5);
}

TEST(AdvantageNorm, ConstantBatchStaysFiniteThroughEpsilon) {
  std::vector<float> a(10, 2.5f);
  normalize_advantages(a.data(), 10, 1e-5f);
  for (float v : a) EXPECT_EQ(v, 0.0f);
}

TEST(AdvantageNorm, PerAgentNormalisesEachAgentSeparately) {
  const int N = 3, rows = 40;
  auto a = values(rows * N, 2);
  for (int r = 0; r < rows; ++r) a[r * N + 2] = a[r * N + 2] * 10.0f + 50.0f;  // agent 2 differs
  AdvantageNormStats st[N];
  normalize_advantages_per_agent(a.data(), rows * N, N, 1e-8f, st);
  EXPECT_GT(st[2].mean, 50.0);
  for (int i = 0; i < N; ++i) {
    double m = 0.0, q = 0.0;
    for (int r = 0; r < rows; ++r) m += a[r * N + i];
    m /= rows;
    for (int r = 0; r < rows; ++r) q += (a[r * N + i] - m) * (a[r * N + i] - m);
    EXPECT_NEAR(m, 0.0, 1e-5) << i;
    EXPECT_NEAR(std::sqrt(q / rows), 1.0, 1e-4) << i;
  }
}

}  // namespace
}  // namespace mf::rl
