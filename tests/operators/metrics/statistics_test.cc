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

}  // namespace
}  // namespace mf::metrics
