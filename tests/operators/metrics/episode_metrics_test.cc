#include "operators/metrics/episode_metrics.h"

#include <gtest/gtest.h>

#include <vector>

namespace mf::metrics {
namespace {

TEST(EpisodeAccumulator, SingleAgentHasZeroCollisionRate) {
  EpisodeAccumulator acc(1, 1);
  acc.reset();
  const double g1[1] = {-0.5}, g2[1] = {-0.2};
  const double local[1] = {0.0};
  const int32_t pairs[1] = {0};
  const double d1[1] = {0.5}, d2[1] = {0.08};
  acc.add_step({g1, local, pairs, d1, nullptr});
  acc.add_step({g2, local, pairs, d2, nullptr});
  const EpisodeMetrics m = acc.result(0);
  EXPECT_EQ(m.steps, 2);
  EXPECT_DOUBLE_EQ(m.raw_return, -0.35);  // 0.5 * G per step
  EXPECT_DOUBLE_EQ(m.team_return, -0.35);
  EXPECT_EQ(m.shaped_return, 0.0);
  EXPECT_DOUBLE_EQ(m.min_landmark_distance, 0.08);
  EXPECT_DOUBLE_EQ(m.mean_landmark_distance, 0.29);
  EXPECT_EQ(m.landmarks_covered, 1.0);
  EXPECT_EQ(m.landmarks_covered_tau, 1.0);
  EXPECT_EQ(m.collision_rate, 0.0);
  EXPECT_EQ(m.collisions, 0.0);
}

// Two envs x three agents, two steps; env 1 is the hand-computed one, env 0 is all zero.
class ThreeAgents : public ::testing::Test {
 protected:
  void feed(EpisodeAccumulator& acc, int begin, int end) {
    // Step 1: D = {0.05, 0.12, 0.3}, G = -0.47, agents 0 and 1 overlap (1 pair), s = {1, 2, 3}.
    // Step 2: D = {0.02, 0.08, 0.14}, G = -0.24, agent 2 overlaps both (2 pairs), s = {0, 0, 3}.
    const double g1[2] = {0.0, -0.47}, g2[2] = {0.0, -0.24};
    const double l1[6] = {0, 0, 0, -1, -1, 0}, l2[6] = {0, 0, 0, -1, -1, -2};
    const int32_t p1[2] = {0, 1}, p2[2] = {0, 2};
    const double d1[6] = {0, 0, 0, 0.05, 0.12, 0.3}, d2[6] = {0, 0, 0, 0.02, 0.08, 0.14};
    const double s1[6] = {0, 0, 0, 1, 2, 3}, s2[6] = {0, 0, 0, 0, 0, 3};
    acc.add_step_rows(begin, end, {g1, l1, p1, d1, s1});
    acc.add_step_rows(begin, end, {g2, l2, p2, d2, s2});
  }
};

TEST_F(ThreeAgents, MatchesHandComputedEpisode) {
  EpisodeAccumulator acc(2, 3);
  acc.reset();
  feed(acc, 0, 2);
  const EpisodeMetrics m = acc.result(1);
  // Per-step mean of r_i at lambda 0.5: 0.5 G + 0.5 mean(C).
  const double step1 = 0.5 * -0.47 + 0.5 * (-2.0 / 3.0);
  const double step2 = 0.5 * -0.24 + 0.5 * (-4.0 / 3.0);
  EXPECT_NEAR(m.raw_return, step1 + step2, 1e-12);
  EXPECT_NEAR(m.team_return, 3.0 * (step1 + step2), 1e-12);
  EXPECT_NEAR(m.shaped_return, 2.0 + 1.0, 1e-12);
  EXPECT_NEAR(m.min_landmark_distance, 0.08, 1e-12);
  EXPECT_NEAR(m.mean_landmark_distance, (0.47 / 3.0 + 0.24 / 3.0) / 2.0, 1e-12);
  EXPECT_NEAR(m.landmarks_covered, 2.0 / 3.0, 1e-12);  // 0.02, 0.08 < 0.1
  EXPECT_EQ(m.landmarks_covered_tau, 1.0);             // all < 0.15
  EXPECT_NEAR(m.collision_rate, (1.0 / 3.0 + 2.0 / 3.0) / 2.0, 1e-12);
  EXPECT_EQ(m.collisions, 3.0);
  EXPECT_EQ(m.steps, 2);

  const EpisodeMetrics zero = acc.result(0);
  EXPECT_EQ(zero.raw_return, 0.0);
  EXPECT_EQ(zero.landmarks_covered, 1.0);  // D = 0 everywhere
  EXPECT_EQ(zero.collisions, 0.0);
}

TEST_F(ThreeAgents, RawReturnIgnoresTheTrainingLocalRatioButOptionsCanChangeIt) {
  AccumulatorOptions opt;
  opt.report_local_ratio = 0.0;  // global term only
  EpisodeAccumulator acc(2, 3, opt);
  acc.reset();
  feed(acc, 1, 2);
  EXPECT_NEAR(acc.result(1).raw_return, -0.47 - 0.24, 1e-12);
}

TEST_F(ThreeAgents, RowRangesAreIndependentAndResetClearsOnlyItsRows) {
  EpisodeAccumulator acc(2, 3);
  acc.reset();
  feed(acc, 1, 2);
  EXPECT_EQ(acc.result(0).steps, 0);
  EXPECT_EQ(acc.result(1).steps, 2);
  feed(acc, 0, 1);
  EXPECT_EQ(acc.result(0).steps, 2);
  acc.reset_rows(1, 2);
  EXPECT_EQ(acc.result(1).steps, 0);
  EXPECT_EQ(acc.result(1).collisions, 0.0);
  EXPECT_EQ(acc.result(0).steps, 2);
  std::vector<EpisodeMetrics> out(2);
  acc.results_rows(0, 2, out.data());
  EXPECT_EQ(out[0].steps, 2);
  EXPECT_EQ(out[1].steps, 0);
}

TEST(EpisodeAccumulator, EmptyEpisodeReportsZeroAverages) {
  EpisodeAccumulator acc(1, 3);
  const EpisodeMetrics m = acc.result(0);
  EXPECT_EQ(m.steps, 0);
  EXPECT_EQ(m.mean_landmark_distance, 0.0);
  EXPECT_EQ(m.collision_rate, 0.0);
}

TEST(MetricNames, AreTheSpecNamesInOrder) {
  std::vector<std::string> names;
  for (Metric m : all_metrics()) names.emplace_back(metric_name(m));
  EXPECT_EQ(names, (std::vector<std::string>{"raw_return", "team_return", "shaped_return",
                                             "min_landmark_distance", "mean_landmark_distance",
                                             "landmarks_covered", "landmarks_covered_tau",
                                             "collision_rate", "collisions"}));
  EXPECT_EQ(static_cast<int>(all_metrics().size()), kMetricCount);
  EpisodeMetrics e;
  e.collision_rate = 0.25;
  e.landmarks_covered_tau = 0.5;
  EXPECT_EQ(metric_value(e, Metric::kCollisionRate), 0.25);
  EXPECT_EQ(metric_value(e, Metric::kLandmarksCoveredTau), 0.5);
}

}  // namespace
}  // namespace mf::metrics
