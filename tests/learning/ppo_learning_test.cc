// Learning tests of the shared PPO machinery on simple_spread (N = 3, 25-step episodes).
// A short seeded run of MAPPO and of IPPO must beat the uniform random policy's raw return by at
// least 5 per agent, evaluated greedily over 100 episodes whose resets are disjoint from training;
// the same run with learning rate 0 must not clear that margin (so the test can fail).
#include <gtest/gtest.h>

#include <cstdio>

#include "operators/ppo/trainer.h"

namespace mf::ppo {
namespace {

// Uniform random policy, N = 3, 25 steps, local_ratio 0.5, 1000 episodes (design/targets.md).
constexpr double kRandomReturn25 = -26.30;
constexpr double kMargin = 5.0;

// 32 envs x 250 iterations x 25 steps = 200,000 env steps (EPyMARL's 200k-step budget), 5 epochs
// x 4 minibatches, library defaults otherwise (no input normalisation, no value clipping).
// Greedy returns at seeds 1-3 (docs/learning.md, experiment L1): -18.4 to -18.9, i.e. 2.4-2.9 per
// agent (5+ standard errors of the 100-episode mean) above the bar of -21.3; lr 0 gives -30.95.
TrainConfig smoke(CriticKind kind, double lr) {
  TrainConfig c;
  c.ppo.critic = kind;
  c.ppo.lr_actor = lr;
  c.ppo.lr_critic = lr;
  c.ppo.epochs = 5;
  c.ppo.minibatches = 4;
  c.agents = 3;
  c.envs = 32;
  c.max_cycles = 25;
  c.iterations = 250;
  c.seed = 1;
  c.threads = 2;  // bitwise the same result as 1 thread (tests/operators/ppo), only faster
  c.eval_episodes = 100;
  return c;
}

double eval_return(const TrainConfig& c, const char* label) {
  TrainResult r = train_ppo(c);
  metrics::EpisodeMetrics m = mean_metrics(r.eval);
  std::printf("%s: %ld env steps, greedy eval over %zu episodes: raw_return %.2f, covered %.3f\n",
              label, static_cast<long>(r.env_steps), r.eval.size(), m.raw_return,
              m.landmarks_covered);
  EXPECT_EQ(r.eval.size(), 100u);
  return m.raw_return;
}

TEST(PpoLearning, MappoBeatsRandomByFivePerAgent) {
  double ret = eval_return(smoke(CriticKind::kCentralised, 7e-4), "mappo");
  EXPECT_GT(ret, kRandomReturn25 + kMargin);
}

TEST(PpoLearning, IppoBeatsRandomByFivePerAgent) {
  double ret = eval_return(smoke(CriticKind::kIndependent, 7e-4), "ippo");
  EXPECT_GT(ret, kRandomReturn25 + kMargin);
}

TEST(PpoLearning, WithLearningRateZeroTheMarginIsNotCleared) {
  double mappo = eval_return(smoke(CriticKind::kCentralised, 0.0), "mappo lr=0");
  EXPECT_FALSE(mappo > kRandomReturn25 + kMargin);
  double ippo = eval_return(smoke(CriticKind::kIndependent, 0.0), "ippo lr=0");
  EXPECT_FALSE(ippo > kRandomReturn25 + kMargin);
}

}  // namespace
}  // namespace mf::ppo
