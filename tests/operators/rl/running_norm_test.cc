#include "operators/rl/running_norm.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "base/counter_rng.h"

namespace mf::rl {
namespace {

// rows x dim data with per-column offset and scale, from a counter-based stream.
std::vector<float> data(int rows, int dim, uint64_t seed) {
  const auto key = rng::StreamKey::make(seed, rng::stream_id("test.norm"), 0, 0);
  std::vector<float> x(rows * dim);
  for (int r = 0; r < rows; ++r) {
    for (int d = 0; d < dim; ++d) {
      x[r * dim + d] = static_cast<float>(100.0 * d + (d + 1) * (key.uniform(r, d, 0) - 0.3));
    }
  }
  return x;
}

TEST(RunningNorm, MeanAndVarianceMatchDirectComputationOverManyBatches) {
  const int dim = 3;
  RunningNorm norm(dim, RunningNormOptions::obs_norm());
  std::vector<float> all;
  const int sizes[] = {1, 7, 50, 3, 200, 2};
  for (int b = 0; b < 6; ++b) {
    const auto x = data(sizes[b], dim, 10 + b);
    norm.update(x.data(), sizes[b]);
    all.insert(all.end(), x.begin(), x.end());
  }
  const int n = static_cast<int>(all.size()) / dim;
  EXPECT_DOUBLE_EQ(norm.count(), n);
  for (int d = 0; d < dim; ++d) {
    double m = 0.0;
    for (int r = 0; r < n; ++r) m += all[r * dim + d];
    m /= n;
    double v = 0.0;
    for (int r = 0; r < n; ++r) v += (all[r * dim + d] - m) * (all[r * dim + d] - m);
    v /= n;
    EXPECT_NEAR(norm.mean(d), m, 1e-9 * (1 + std::abs(m)));
    EXPECT_NEAR(norm.variance(d), v, 1e-9);
    EXPECT_NEAR(norm.stddev(d), std::sqrt(v + 1e-8), 1e-9);
  }
}

TEST(RunningNorm, MergeIsIndependentOfOrderAndSplit) {
  const int dim = 2;
  const auto a = data(31, dim, 1), b = data(5, dim, 2), c = data(64, dim, 3);
  RunningNorm na(dim), nb(dim), nc(dim), serial(dim);
  na.update(a.data(), 31);
  nb.update(b.data(), 5);
  nc.update(c.data(), 64);
  serial.update(c.data(), 64);
  serial.update(a.data(), 31);
  serial.update(b.data(), 5);
  RunningNorm abc = na;  // (a + b) + c
  abc.merge(nb);
  abc.merge(nc);
  RunningNorm cba = nc;  // c + (b + a)
  RunningNorm ba = nb;
  ba.merge(na);
  cba.merge(ba);
  for (int d = 0; d < dim; ++d) {
    EXPECT_NEAR(abc.mean(d), cba.mean(d), 1e-10);
    EXPECT_NEAR(abc.variance(d), cba.variance(d), 1e-10);
    EXPECT_NEAR(abc.mean(d), serial.mean(d), 1e-10);
    EXPECT_NEAR(abc.variance(d), serial.variance(d), 1e-10);
  }
  EXPECT_DOUBLE_EQ(abc.count(), 100.0);
}

// MAPPO's ValueNorm written the way it is published (EMA of mean and mean of squares with a
// debiasing term, one decay step per update call), in double.
struct MappoValueNormReference {
  double beta, mean = 0.0, mean_sq = 0.0, debias = 0.0;
  void update(const std::vector<float>& x) {
    double m = 0.0, q = 0.0;
    for (float v : x) {
      m += v;
      q += static_cast<double>(v) * v;
    }
    m /= x.size();
    q /= x.size();
    mean = beta * mean + (1 - beta) * m;
    mean_sq = beta * mean_sq + (1 - beta) * q;
    debias = beta * debias + (1 - beta);
  }
  double debiased_mean() const { return mean / std::max(debias, 1e-5); }
  double debiased_var() const {
    const double m = debiased_mean();
    return std::max(mean_sq / std::max(debias, 1e-5) - m * m, 1e-2);
  }
};

TEST(RunningNorm, DecayedFormEqualsMappoValueNormForConstantBatchSize) {
  RunningNormOptions opt = RunningNormOptions::value_norm();
  opt.beta = 0.8;  // strong decay so that the weighting matters
  RunningNorm norm(1, opt);
  MappoValueNormReference ref{0.8};
  for (int u = 0; u < 20; ++u) {
    auto x = data(16, 1, 100 + u);
    for (float& v : x) v = v * (1.0f + 0.2f * u) + 0.5f * u;  // drifting targets
    norm.update(x.data(), 16);
    ref.update(x);
    EXPECT_NEAR(norm.mean(0), ref.debiased_mean(), 1e-9) << u;
    EXPECT_NEAR(norm.variance(0), ref.debiased_var(), 1e-9) << u;
  }
}

TEST(RunningNorm, DefaultValueNormWeightsRecentBatchesAlmostEqually) {
  RunningNorm norm(1, RunningNormOptions::value_norm());
  RunningNorm exact(1, RunningNormOptions{1.0, 0.0, 1e-2, 0.0f});
  for (int u = 0; u < 10; ++u) {
    const auto x = data(8, 1, 200 + u);
    norm.update(x.data(), 8);
    exact.update(x.data(), 8);
  }
  EXPECT_NEAR(norm.mean(0), exact.mean(0), 1e-4);
  EXPECT_LT(norm.count(), 80.0);  // but the past is decayed
}

TEST(RunningNorm, NormaliseThenDenormaliseRoundTrips) {
  const int dim = 4;
  RunningNorm norm(dim, RunningNormOptions::value_norm());
  const auto x = data(40, dim, 5);
  norm.update(x.data(), 40);
  std::vector<float> y(x.size()), z(x.size());
  norm.normalize(x.data(), y.data(), 40);
  norm.denormalize(y.data(), z.data(), 40);
  for (size_t i = 0; i < x.size(); ++i) EXPECT_NEAR(z[i], x[i], 1e-4 * (1 + std::abs(x[i])));
  // Normalised columns have mean ~0 and std ~1 (var above the floor here).
  for (int d = 0; d < dim; ++d) {
    double m = 0.0, q = 0.0;
    for (int r = 0; r < 40; ++r) m += y[r * dim + d];
    m /= 40;
    for (int r = 0; r < 40; ++r) q += (y[r * dim + d] - m) * (y[r * dim + d] - m);
    EXPECT_NEAR(m, 0.0, 1e-4);
    EXPECT_NEAR(std::sqrt(q / 40), 1.0, 1e-3);
  }
}

TEST(RunningNorm, IsIdentityBeforeAnyUpdateAndClipsWhenAsked) {
  RunningNorm norm(1, RunningNormOptions{1.0, 0.0, 0.0, 2.0f});
  float v[3] = {-5.0f, 0.5f, 7.0f};
  norm.normalize(v, v, 3);
  EXPECT_FLOAT_EQ(v[0], -2.0f);
  EXPECT_FLOAT_EQ(v[1], 0.5f);
  EXPECT_FLOAT_EQ(v[2], 2.0f);
}

TEST(RunningNorm, VarianceFloorApplies) {
  RunningNorm norm(1, RunningNormOptions::value_norm());
  const float same[4] = {3.0f, 3.0f, 3.0f, 3.0f};
  norm.update(same, 4);
  EXPECT_DOUBLE_EQ(norm.variance(0), 1e-2);
  float v = 3.1f;
  norm.normalize(&v, &v, 1);
  EXPECT_NEAR(v, 1.0f, 1e-4);
}

TEST(RunningNorm, SaveLoadRoundTripRestoresBehaviour) {
  const int dim = 3;
  RunningNorm a(dim, RunningNormOptions::value_norm());
  const auto x = data(25, dim, 9);
  a.update(x.data(), 25);
  a.update(x.data(), 10);
  const NamedVectors state = a.save_state("value_norm.");
  ASSERT_EQ(state.count("value_norm.count"), 1u);
  ASSERT_EQ(state.at("value_norm.mean").size(), 3u);
  RunningNorm b(dim, RunningNormOptions::value_norm());
  std::string err;
  ASSERT_TRUE(b.load_state(state, "value_norm.", &err)) << err;
  EXPECT_EQ(b.count(), a.count());
  std::vector<float> ya(x.size()), yb(x.size());
  a.normalize(x.data(), ya.data(), 25);
  b.normalize(x.data(), yb.data(), 25);
  EXPECT_EQ(ya, yb);
  // Continuing to update both gives the same statistics.
  a.update(x.data(), 5);
  b.update(x.data(), 5);
  for (int d = 0; d < dim; ++d) EXPECT_EQ(a.mean(d), b.mean(d));
}

TEST(RunningNorm, LoadRejectsMissingKeyOrWrongSizeAndKeepsState) {
  RunningNorm a(2);
  const float x[4] = {1.0f, 2.0f, 3.0f, 5.0f};
  a.update(x, 2);
  NamedVectors s = a.save_state();
  s["mean"].push_back(0.0);
  RunningNorm b(2);
  std::string err;
  EXPECT_FALSE(b.load_state(s, "", &err));
  EXPECT_NE(err.find("mean"), std::string::npos) << err;
  EXPECT_EQ(b.count(), 0.0);
  s.erase("m2");
  EXPECT_FALSE(b.load_state(s, "", &err));
  EXPECT_NE(err.find("m2"), std::string::npos) << err;
}

}  // namespace
}  // namespace mf::rl
