// QMIX learns through the graph: pipelines/qmix_smoke.json (8 envs x 250 schedule episodes x 25
// steps = 50,000 env steps, raw reward at local_ratio 0.5, seed 1), trained in process and
// evaluated greedily by its evaluation section (100 episodes), must beat the uniform random
// policy's raw return by 4 per agent and by four standard errors; with learning rate 0 it must
// not, so the test can fail. Checked with the MLP agent and with the entity-encoder agent.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "tests/learning/learn.h"

namespace mf::test {
namespace {

// Uniform random policy, N = 3, 25 steps, local_ratio 0.5, 1000 episodes (design/targets.md).
constexpr double kRandomReturn25 = -26.30;
constexpr double kBar = kRandomReturn25 + 4.0;

// The agent reading its observation through the entity encoder (docs/learning.md section 11),
// with 16 gradient steps per schedule episode instead of 4: like qmix_entity.json at the
// report's setting (600 instead of 150), it needs more steps per sample than the MLP agent
// (with 4: -30.0, below random; with 8: -25.9; with 16: -20.6, seed 1).
const std::vector<std::string> kEntityAgent = {"resources.learner.params.agent=\"entity\"",
                                               "graphs.update.update.params.updates=16"};

void expect_learns(const std::vector<std::string>& sets, const char* label) {
  const Learned l = learn_and_evaluate("qmix_smoke.json", sets, label, kBar, kRandomReturn25);
  ASSERT_TRUE(l.ok);
  EXPECT_EQ(l.env_steps, 50000);
  EXPECT_EQ(l.episodes, 100);
  EXPECT_GT(l.mean, kBar);
  EXPECT_GT(l.mean - 4 * l.se, kRandomReturn25);
}

void expect_does_not_learn(const std::vector<std::string>& sets, const char* label) {
  const Learned l = learn_and_evaluate("qmix_smoke.json", sets, label, kBar, kRandomReturn25);
  ASSERT_TRUE(l.ok);
  EXPECT_EQ(l.episodes, 100);
  EXPECT_FALSE(l.mean > kBar) << l.mean;
}

TEST(QmixLearning, SmokeBeatsRandomByFourPerAgent) {
  expect_learns({}, "qmix_smoke");
}

TEST(QmixLearning, SmokeWithTheEntityAgentBeatsRandomByFourPerAgent) {
  expect_learns(kEntityAgent, "qmix_smoke, entity agent");
}

TEST(QmixLearning, WithLearningRateZeroTheMarginIsNotCleared) {
  expect_does_not_learn({"resources.learner.params.lr=0"}, "qmix_smoke lr=0");
  expect_does_not_learn(kEntityAgent + std::vector<std::string>{"resources.learner.params.lr=0"},
                        "qmix_smoke, entity agent, lr=0");
}

}  // namespace
}  // namespace mf::test
