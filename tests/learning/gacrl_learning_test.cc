// GACRL learns through the graph: pipelines/gacrl_smoke.json (8 envs x 150 schedule episodes x 25
// steps = 30,000 env steps, raw reward at local_ratio 0.5, seed 1), trained in process and
// evaluated greedily (actions and messages) by its evaluation section (100 episodes), must beat
// the uniform random policy's raw return by 4 per agent and by four standard errors; with both
// learning rates 0 it must not, so the test can fail.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "tests/learning/learn.h"

namespace mf::test {
namespace {

// Uniform random policy, N = 3, 25 steps, local_ratio 0.5, 1000 episodes (design/targets.md).
constexpr double kRandomReturn25 = -26.30;
constexpr double kBar = kRandomReturn25 + 4.0;

TEST(GacrlLearning, SmokeBeatsRandomByFourPerAgent) {
  const Learned l =
      learn_and_evaluate("gacrl_smoke.json", {}, "gacrl_smoke", kBar, kRandomReturn25);
  ASSERT_TRUE(l.ok);
  EXPECT_EQ(l.env_steps, 30000);
  EXPECT_EQ(l.episodes, 100);
  EXPECT_GT(l.mean, kBar);
  EXPECT_GT(l.mean - 4 * l.se, kRandomReturn25);
}

TEST(GacrlLearning, WithLearningRateZeroTheMarginIsNotCleared) {
  const Learned l = learn_and_evaluate(
      "gacrl_smoke.json", {"resources.actor.params.lr=0", "resources.critic.params.lr=0"},
      "gacrl_smoke lr=0", kBar, kRandomReturn25);
  ASSERT_TRUE(l.ok);
  EXPECT_EQ(l.episodes, 100);
  EXPECT_FALSE(l.mean > kBar) << l.mean;
}

}  // namespace
}  // namespace mf::test
