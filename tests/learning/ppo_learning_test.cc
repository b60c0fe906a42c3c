// Learning tests through the graph: the shipped MAPPO and IPPO pipelines, trained in process by
// train::TrainSession (the loop `marlflow train` runs) and evaluated greedily by train::Evaluator
// (the pipeline's evaluation section: 100 episodes of 25 steps from an evaluation seed whose
// resets no training episode starts from), must beat the uniform random policy's raw return by 5
// per agent; the same runs with learning rate 0 (`--set`) must not, so the tests can fail. MAPPO
// is checked with its MLP actor and with the entity-encoder actor.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "tests/learning/learn.h"

namespace mf::test {
namespace {

// Uniform random policy, N = 3, 25 steps, local_ratio 0.5, 1000 episodes (design/targets.md).
constexpr double kRandomReturn25 = -26.30;
constexpr double kMargin = 5.0;
constexpr double kBar = kRandomReturn25 + kMargin;

// 32 envs x 250 schedule episodes x 25 steps = 200,000 env steps (EPyMARL's 200k-step budget),
// 5 epochs x 4 minibatches, raw reward at local_ratio 0.5, constant learning rate, seed 1.
// mappo_learn.json is that cut of mappo_converge.json; IPPO gets the same cut of
// ippo_converge.json through overrides (there is no shipped ippo_learn.json).
const std::vector<std::string> kIppoLearn = {
    "schedule.episodes=250", "resources.curriculum.params.episodes=250",
    "resources.actor.params.lr_decay_episodes=0", "resources.critic.params.lr_decay_episodes=0"};
const std::vector<std::string> kFrozen = {"resources.actor.params.lr=0",
                                          "resources.critic.params.lr=0"};

void expect_learns(const Learned& l) {
  ASSERT_TRUE(l.ok);
  EXPECT_EQ(l.env_steps, 200000);
  EXPECT_EQ(l.episodes, 100);
  EXPECT_GT(l.mean, kBar);
  EXPECT_GT(l.mean - 4 * l.se, kRandomReturn25);  // and by more than four standard errors
}

void expect_does_not_learn(const Learned& l) {
  ASSERT_TRUE(l.ok);
  EXPECT_EQ(l.episodes, 100);
  EXPECT_FALSE(l.mean > kBar) << l.mean;
}

TEST(PpoLearning, MappoBeatsRandomByFivePerAgent) {
  expect_learns(learn_and_evaluate("mappo_learn.json", {}, "mappo_learn", kBar, kRandomReturn25));
}

TEST(PpoLearning, IppoBeatsRandomByFivePerAgent) {
  expect_learns(learn_and_evaluate("ippo_converge.json", kIppoLearn, "ippo_converge cut to 200k",
                                   kBar, kRandomReturn25));
}

// The actor reading its observation through the entity encoder (docs/learning.md section 11).
const std::vector<std::string> kEntityActor = {"resources.actor.params.encoder=\"entity\""};

TEST(PpoLearning, MappoWithTheEntityActorBeatsRandomByFivePerAgent) {
  expect_learns(learn_and_evaluate("mappo_learn.json", kEntityActor, "mappo_learn, entity actor",
                                   kBar, kRandomReturn25));
}

TEST(PpoLearning, WithLearningRateZeroTheMarginIsNotCleared) {
  expect_does_not_learn(
      learn_and_evaluate("mappo_learn.json", kFrozen, "mappo_learn lr=0", kBar, kRandomReturn25));
  expect_does_not_learn(learn_and_evaluate("mappo_learn.json", kEntityActor + kFrozen,
                                           "mappo_learn, entity actor, lr=0", kBar,
                                           kRandomReturn25));
  expect_does_not_learn(learn_and_evaluate("ippo_converge.json", kIppoLearn + kFrozen,
                                           "ippo cut to 200k lr=0", kBar, kRandomReturn25));
}

}  // namespace
}  // namespace mf::test
