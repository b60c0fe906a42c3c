#include "operators/curriculum/shaping.h"

#include <gtest/gtest.h>

#include <vector>

namespace mf::curriculum {
namespace {

TEST(ShapingBonus, MatchesHandComputedValue) {
  // tau = 0.5, D = {0.1, 0.25, 0.8}:
  // proximity terms 0.8, 0.5, 0 -> B_prox = 10 * 1.3 / 3; covered 2 -> B_cov = 3 * 2 / 3.
  const double d[3] = {0.1, 0.25, 0.8};
  EXPECT_NEAR(shaping_bonus(d, 3, 0.5, {}), 10.0 * 1.3 / 3.0 + 2.0, 1e-12);
}

TEST(ShapingBonus, ZeroWhenEveryLandmarkIsFarther) {
  const double d[2] = {0.5, 2.0};
  EXPECT_EQ(shaping_bonus(d, 2, 0.5, {}), 0.0);  // D = tau is neither within nor proximate
}

TEST(ShapingBonus, FullWhenEveryLandmarkIsOccupiedExactly) {
  const double d[3] = {0.0, 0.0, 0.0};
  EXPECT_DOUBLE_EQ(shaping_bonus(d, 3, 0.15, {}), 13.0);
}

TEST(ShapingBonus, UsesTheGivenWeights) {
  const double d[1] = {0.05};
  ShapingParams p;
  p.proximity_weight = 2.0;
  p.coverage_weight = 0.5;
  EXPECT_NEAR(shaping_bonus(d, 1, 0.1, p), 2.0 * 0.5 + 0.5, 1e-12);
}

TEST(ShapingBonus, CrowdingOneLandmarkPaysLessThanCoveringDistinctOnes) {
  // Landmarks at x = 0, 1, 2 (y = 0); tau = 0.15.
  // Crowded: all three agents sit on landmark 0 -> D = {0, 1, 2}.
  // Spread: one agent per landmark, each 0.05 away -> D = {0.05, 0.05, 0.05}.
  const double crowded[3] = {0.0, 1.0, 2.0};
  const double spread[3] = {0.05, 0.05, 0.05};
  const double b_crowded = shaping_bonus(crowded, 3, 0.15, {});
  const double b_spread = shaping_bonus(spread, 3, 0.15, {});
  EXPECT_NEAR(b_crowded, 10.0 / 3.0 + 1.0, 1e-12);
  EXPECT_NEAR(b_spread, 10.0 * (2.0 / 3.0) + 3.0, 1e-12);
  EXPECT_GT(b_spread, 2.0 * b_crowded);
}

TEST(ShapeRewardsRows, AddsTheEnvBonusToEveryAgentOfTheRowRangeOnly) {
  const int n = 2;
  // Three envs; only rows [1, 3) are shaped.
  const std::vector<double> nearest = {0.0, 0.0, /*env1*/ 0.05, 1.0, /*env2*/ 0.2, 0.2};
  const std::vector<double> raw = {-1.0, -2.0, -3.0, -4.0, -5.0, -6.0};
  std::vector<double> shaped(6, 99.0);
  std::vector<double> bonus(3, 99.0);
  shape_rewards_rows(n, 1, 3, nearest.data(), raw.data(), 0.1, {}, shaped.data(), bonus.data());
  const double b1 = 10.0 * 0.5 / 2.0 + 3.0 * 1.0 / 2.0;  // D=0.05 of tau=0.1
  EXPECT_EQ(shaped[0], 99.0);
  EXPECT_EQ(shaped[1], 99.0);
  EXPECT_NEAR(shaped[2], -3.0 + b1, 1e-12);
  EXPECT_NEAR(shaped[3], -4.0 + b1, 1e-12);
  EXPECT_EQ(shaped[4], -5.0);
  EXPECT_EQ(shaped[5], -6.0);
  EXPECT_EQ(bonus[0], 99.0);
  EXPECT_NEAR(bonus[1], b1, 1e-12);
  EXPECT_EQ(bonus[2], 0.0);
}

TEST(ShapeRewardsRows, WorksInPlace) {
  const std::vector<double> nearest = {0.0};
  std::vector<double> r = {-0.5};
  shape_rewards_rows(1, 0, 1, nearest.data(), r.data(), 0.15, {}, r.data());
  EXPECT_DOUBLE_EQ(r[0], -0.5 + 13.0);
}

}  // namespace
}  // namespace mf::curriculum
