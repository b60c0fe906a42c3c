#include "operators/metrics/statistics.h"

#include <gtest/gtest.h>

#include <cmath>

namespace mf::metrics {
namespace {

TEST(Summarize, UsesTheSampleStandardDeviation) {
  const Summary s = summarize(std::vector<double>{1, 2, 3, 4});
  EXPECT_EQ(s.n, 4);
  EXPECT_DOUBLE_EQ(s.mean, 2.5);
  EXPECT_NEAR(s.std, std::sqrt(5.0 / 3.0), 1e-15);  // divisor n - 1 = 3
}

TEST(Summarize, SingleValueHasNoStandardDeviation) {
  const Summary s = summarize(std::vector<double>{7});
  EXPECT_EQ(s.mean, 7.0);
  EXPECT_TRUE(std::isnan(s.std));
  EXPECT_TRUE(std::isnan(summarize(std::vector<double>{}).mean));
}

struct Quantile {
  double p;
  double dof;
  double t;  // from published t tables (R's qt to 8 digits)
};

TEST(StudentT, QuantilesMatchPublishedTables) {
  const Quantile cases[] = {
      {0.975, 1, 12.7062047},   {0.975, 2, 4.30265273}, {0.975, 3, 3.18244631},
      {0.975, 4, 2.77644511},   {0.975, 9, 2.26215716}, {0.975, 29, 2.04522964},
      {0.95, 10, 1.81246112},   {0.995, 3, 5.84090931}, {0.9, 1, 3.07768354},
      {0.975, 1e7, 1.95996435},
  };
  for (const Quantile& q : cases) {
    EXPECT_NEAR(student_t_quantile(q.p, q.dof), q.t, 1e-7 * q.t) << q.p << " " << q.dof;
    EXPECT_NEAR(student_t_quantile(1.0 - q.p, q.dof), -q.t, 1e-7 * q.t);
  }
  EXPECT_EQ(student_t_quantile(0.5, 5), 0.0);
}

TEST(StudentT, RejectsInvalidArguments) {
  EXPECT_TRUE(std::isnan(student_t_quantile(0.975, 0)));
  EXPECT_TRUE(std::isnan(student_t_quantile(1.0, 3)));
  EXPECT_TRUE(std::isnan(student_t_quantile(0.0, 3)));
}

TEST(StudentT, CdfInvertsTheQuantileAndMatchesCauchy) {
  EXPECT_NEAR(student_t_cdf(1.0, 1), 0.75, 1e-14);  // dof 1 is the Cauchy distribution
  EXPECT_NEAR(student_t_cdf(-1.0, 1), 0.25, 1e-14);
  EXPECT_EQ(student_t_cdf(0.0, 4), 0.5);
  for (double dof : {1.0, 2.0, 5.0, 30.0}) {
    for (double p : {0.6, 0.9, 0.975, 0.999}) {
      EXPECT_NEAR(student_t_cdf(student_t_quantile(p, dof), dof), p, 1e-12);
    }
  }
}

TEST(SummarizeSeeds, GivesPooledStatsSeedMeansAndTheirConfidenceInterval) {
  // Seed means 1, 2, 3 from unequal episode counts.
  const SeedSummary s = summarize_seeds({{0.5, 1.5}, {2, 2, 1, 3}, {3}});
  EXPECT_EQ(s.episodes.n, 7);
  EXPECT_NEAR(s.episodes.mean, 13.0 / 7.0, 1e-15);
  ASSERT_EQ(s.seed_means.size(), 3u);
  EXPECT_DOUBLE_EQ(s.seed_means[0], 1.0);
  EXPECT_DOUBLE_EQ(s.seed_means[1], 2.0);
  EXPECT_DOUBLE_EQ(s.seed_means[2], 3.0);
  EXPECT_DOUBLE_EQ(s.seeds.mean, 2.0);
  EXPECT_DOUBLE_EQ(s.seeds.std, 1.0);
  const double half = 4.30265273 / std::sqrt(3.0);  // t(0.975, 2) * sd / sqrt(S)
  EXPECT_NEAR(s.ci_half_width, half, 1e-7);
  EXPECT_NEAR(s.ci_low, 2.0 - half, 1e-7);
  EXPECT_NEAR(s.ci_high, 2.0 + half, 1e-7);
}

TEST(SummarizeSeeds, FiveSeedsUseFourDegreesOfFreedom) {
  const SeedSummary s = summarize_seeds({{1}, {2}, {3}, {4}, {5}});
  EXPECT_NEAR(s.ci_half_width, 2.77644511 * std::sqrt(2.5) / std::sqrt(5.0), 1e-7);
}

TEST(SummarizeSeeds, OneSeedHasNoConfidenceInterval) {
  const SeedSummary s = summarize_seeds({{1, 2, 3}});
  EXPECT_DOUBLE_EQ(s.seeds.mean, 2.0);
  EXPECT_DOUBLE_EQ(s.episodes.std, 1.0);
  EXPECT_TRUE(std::isnan(s.ci_low));
  EXPECT_TRUE(std::isnan(s.ci_half_width));
}

TEST(InterquartileMean, CutsAQuarterOfEachEnd) {
  EXPECT_DOUBLE_EQ(interquartile_mean({8, 1, 7, 2, 6, 3, 5, 4}), 4.5);  // mean of 3, 4, 5, 6
  EXPECT_DOUBLE_EQ(interquartile_mean({1, 2, 3, 100}), 2.5);           // the outlier is cut
  EXPECT_DOUBLE_EQ(interquartile_mean({-1, 0, 10, 20, 30, 40, 1000}), 20.0);  // cut 1 each side
  EXPECT_DOUBLE_EQ(interquartile_mean({2, 4, 9}), 5.0);  // n < 4: nothing cut, the mean
  EXPECT_TRUE(std::isnan(interquartile_mean({})));
}

TEST(QuantileSorted, InterpolatesLinearlyBetweenOrderStatistics) {
  const std::vector<double> v = {0, 10, 20, 30, 40};
  EXPECT_DOUBLE_EQ(quantile_sorted(v, 0.0), 0.0);
  EXPECT_DOUBLE_EQ(quantile_sorted(v, 1.0), 40.0);
  EXPECT_DOUBLE_EQ(quantile_sorted(v, 0.5), 20.0);
  EXPECT_DOUBLE_EQ(quantile_sorted(v, 0.025), 1.0);  // position 0.1
  EXPECT_DOUBLE_EQ(quantile_sorted(v, 0.975), 39.0);
}

TEST(IqmBootstrap, ConstantDataGiveAPointInterval) {
  const Interval ci = iqm_bootstrap_ci({{3, 3, 3}, {3, 3}}, 500, 1);
  EXPECT_DOUBLE_EQ(ci.low, 3.0);
  EXPECT_DOUBLE_EQ(ci.high, 3.0);
}

TEST(IqmBootstrap, ResamplesSeedsSoTheSpreadBetweenSeedsIsInTheInterval) {
  // Seed A scores 0 and seed B scores 1 in every episode. A replicate that draws (A, A) has IQM
  // 0, (B, B) 1, (A, B) 0.5; each of the two pure draws has probability 1/4, so the 2.5% and
  // 97.5% quantiles of 2000 replicates are 0 and 1. A bootstrap of episodes within each seed
  // alone would give the point interval [0.5, 0.5].
  const Interval ci = iqm_bootstrap_ci({{0, 0, 0, 0}, {1, 1, 1, 1}}, 2000, 7);
  EXPECT_DOUBLE_EQ(ci.low, 0.0);
  EXPECT_DOUBLE_EQ(ci.high, 1.0);
}

TEST(IqmBootstrap, IsAPureFunctionOfDataAndSeedAndCoversTheIqm) {
  std::vector<std::vector<double>> per_seed(3);
  for (int s = 0; s < 3; ++s)
    for (int i = 0; i < 50; ++i) per_seed[s].push_back(s + std::sin(i * 1.7 + s) * 2.0);
  const Interval a = iqm_bootstrap_ci(per_seed, 1000, 11);
  const Interval b = iqm_bootstrap_ci(per_seed, 1000, 11);
  const Interval c = iqm_bootstrap_ci(per_seed, 1000, 12);
  EXPECT_EQ(a.low, b.low);
  EXPECT_EQ(a.high, b.high);
  EXPECT_NE(a.low, c.low);
  std::vector<double> pooled;
  for (const auto& s : per_seed) pooled.insert(pooled.end(), s.begin(), s.end());
  const double iqm = interquartile_mean(pooled);
  EXPECT_LT(a.low, iqm);
  EXPECT_GT(a.high, iqm);
  EXPECT_LT(a.high - a.low, 4.0);  // bounded by the data's range
  const Interval narrow = iqm_bootstrap_ci(per_seed, 1000, 11, 0.5);
  EXPECT_GT(narrow.low, a.low);
  EXPECT_LT(narrow.high, a.high);
}

TEST(IqmBootstrap, NoEpisodesGiveNaN) {
  const Interval ci = iqm_bootstrap_ci({}, 100, 1);
  EXPECT_TRUE(std::isnan(ci.low));
  EXPECT_TRUE(std::isnan(ci.high));
}

}  // namespace
}  // namespace mf::metrics
