#include "operators/gacrl/adaptive_exploration.h"

#include <gtest/gtest.h>

namespace mf::gacrl {
namespace {

TEST(AdaptiveExploration, DecaysWhileImprovingRisesWhenStalledStaysInBounds) {
  AdaptiveExplorationConfig c;
  ASSERT_EQ(c.check(), "");
  AdaptiveExploration a(c);
  EXPECT_DOUBLE_EQ(a.update(0.1), 0.01);  // baseline
  double prev = a.value();
  for (int k = 1; k <= 5; ++k) {  // steadily better coverage: the coefficient falls
    a.update(0.1 + 0.1 * k);
    EXPECT_LT(a.value(), prev);
    prev = a.value();
  }
  const double low_point = a.value();
  // Coverage collapses: once the fast average falls below the slow baseline the coefficient
  // rises (a few episodes after the fall, when the recent average has caught up with it).
  for (int k = 0; k < 20; ++k) a.update(0.0);
  EXPECT_GT(a.value(), low_point);
  EXPECT_LT(a.average(), a.baseline());
  for (int k = 0; k < 200; ++k) a.update(0.0);  // stalled for long: capped at high
  EXPECT_DOUBLE_EQ(a.value(), c.high);
  for (int k = 0; k < 200; ++k) a.update(1.0 + k);  // improving for long: floored at low
  EXPECT_DOUBLE_EQ(a.value(), c.low);
  EXPECT_EQ(a.updates(), 426);  // 1 + 5 + 20 + 200 + 200
}

TEST(AdaptiveExploration, StateRoundTripsAndTheSequenceContinuesExactly) {
  AdaptiveExploration a(AdaptiveExplorationConfig{});
  const double figures[] = {0.2, 0.25, 0.22, 0.22, 0.4, 0.1, 0.3};
  for (double f : figures) a.update(f);
  StateDict d;
  a.save(d, "explore");
  AdaptiveExploration b(AdaptiveExplorationConfig{});
  ASSERT_TRUE(b.load(d, "explore").ok());
  for (double f : {0.5, 0.05, 0.6}) EXPECT_EQ(a.update(f), b.update(f));
  EXPECT_EQ(a.average(), b.average());
  EXPECT_EQ(a.baseline(), b.baseline());
  StateDict empty;
  EXPECT_FALSE(b.load(empty, "explore").ok());
}

TEST(AdaptiveExploration, ConfigCheckNamesTheProblem) {
  AdaptiveExplorationConfig c;
  c.initial = 1.0;
  EXPECT_NE(c.check().find("initial"), std::string::npos);
  c = AdaptiveExplorationConfig{};
  c.smoothing = 0;
  EXPECT_NE(c.check().find("smoothing"), std::string::npos);
  c = AdaptiveExplorationConfig{};
  c.baseline_smoothing = 0.5;  // slower than the fast average is required
  EXPECT_NE(c.check().find("baseline_smoothing"), std::string::npos);
}

}  // namespace
}  // namespace mf::gacrl
