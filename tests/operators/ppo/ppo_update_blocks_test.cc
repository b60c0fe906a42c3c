// The PPO update in fixed env blocks (PpoConfig::update_blocks, operators/ppo/update_blocks.h):
// each block's rows are exactly its envs' rows of the minibatch in minibatch order; the blocks'
// gradients add up to the one-tape update's (to rounding); the bits do not depend on the order
// or the threads the blocks run on; the memory estimate counts a gradient buffer per block.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <thread>
#include <vector>

#include "bench/ppo_workload.h"
#include "operators/ppo/actor.h"
#include "operators/ppo/critic.h"
#include "operators/rl/minibatch.h"

namespace mf::ppo {
namespace {

constexpr int kSteps = 5, kEnvs = 8;

PpoConfig config(int blocks) {
  PpoConfig c;
  c.epochs = 2;
  c.minibatches = 3;
  c.update_blocks = blocks;
  c.entropy_coef = 0.01;
  c.use_value_clip = true;  // the clipped term and its statistic go through the blocks too
  return c;
}

struct Trained {
  std::vector<float> actor, critic;
  ActorStats a;
  CriticStats c;
};

Trained train(int blocks, const BlockRunner& run) {
  const TaskShape shape;  // N = 3, 18-float observations, 5 actions
  const PpoConfig c = config(blocks);
  PpoActor actor(c, shape, 3);
  PpoCritic critic(c, shape, 3);
  rl::RolloutBuffer b(
      rl::RolloutConfig{kSteps, kEnvs, shape.agents, actor.input_dim(), 0, critic.input_dim()});
  Trained out;
  for (uint64_t update = 0; update < 2; ++update) {
    bench::fill_random_rollout(b, actor, update);
    out.a = actor.train(b, 11, update, run);
    out.c = critic.train(b, 11, update, run);
  }
  out.actor.assign(actor.params().values(), actor.params().values() + actor.params().size());
  out.critic.assign(critic.params().values(), critic.params().values() + critic.params().size());
  return out;
}

bool same_bits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

double max_rel_diff(const std::vector<float>& a, const std::vector<float>& b) {
  double worst = 0.0;
  for (size_t i = 0; i < a.size(); ++i)
    worst = std::max(worst, std::abs(static_cast<double>(a[i]) - b[i]) /
                                std::max(1e-3, std::abs(static_cast<double>(a[i]))));
  return worst;
}

TEST(PpoUpdateBlocks, EachBlockHoldsItsEnvsRowsInMinibatchOrder) {
  const int N = 3, B = 4;
  rl::MinibatchSampler sampler(static_cast<int64_t>(kSteps) * kEnvs * N, 3);
  sampler.shuffle(5, 1, 0);
  EnvBlockSplit split(B, kEnvs, N, sampler.max_minibatch_size());
  for (int m = 0; m < sampler.minibatch_count(); ++m) {
    const std::span<const int32_t> idx = sampler.minibatch(m);
    split.split(idx);
    size_t total = 0;
    for (int k = 0; k < B; ++k) {
      std::vector<int32_t> expected;  // the minibatch's rows of envs [2k, 2k + 2), in order
      for (int32_t s : idx)
        if ((s % (kEnvs * N)) / N / (kEnvs / B) == k) expected.push_back(s);
      const std::span<const int32_t> got = split.rows(k);
      EXPECT_EQ(std::vector<int32_t>(got.begin(), got.end()), expected) << "block " << k;
      total += got.size();
    }
    EXPECT_EQ(total, idx.size());
  }
}

TEST(PpoUpdateBlocks, TheBitsDoNotDependOnTheOrderOrThreadsTheBlocksRunOn) {
  const Trained in_order = train(4, run_blocks_in_order);
  const Trained reversed = train(4, [](int n, const std::function<void(int)>& fn) {
    for (int k = n - 1; k >= 0; --k) fn(k);
  });
  const Trained threads = train(4, [](int n, const std::function<void(int)>& fn) {
    std::thread odd([&] {
      for (int k = 1; k < n; k += 2) fn(k);
    });
    for (int k = 0; k < n; k += 2) fn(k);
    odd.join();
  });
  for (const Trained* t : {&reversed, &threads}) {
    EXPECT_TRUE(same_bits(in_order.actor, t->actor));
    EXPECT_TRUE(same_bits(in_order.critic, t->critic));
    EXPECT_EQ(in_order.a.policy_loss, t->a.policy_loss);
    EXPECT_EQ(in_order.a.grad_norm, t->a.grad_norm);
    EXPECT_EQ(in_order.c.value_loss, t->c.value_loss);
  }
}

TEST(PpoUpdateBlocks, BlockGradientsAddUpToTheOneTapeUpdate) {
  const Trained one = train(1, run_blocks_in_order);
  for (int blocks : {2, 4, 8}) {
    const Trained b = train(blocks, run_blocks_in_order);
    // The same update but for the order of the sums: equal to float rounding after 12 steps.
    EXPECT_LT(max_rel_diff(one.actor, b.actor), 1e-4) << blocks << " blocks";
    EXPECT_LT(max_rel_diff(one.critic, b.critic), 1e-4) << blocks << " blocks";
    EXPECT_NEAR(one.a.policy_loss, b.a.policy_loss, 1e-5) << blocks << " blocks";
    EXPECT_NEAR(one.a.entropy, b.a.entropy, 1e-5) << blocks << " blocks";
    EXPECT_NEAR(one.a.approx_kl, b.a.approx_kl, 1e-6) << blocks << " blocks";
    // Counts of rows past a threshold: a row at the boundary may fall either side.
    EXPECT_NEAR(one.a.clip_fraction, b.a.clip_fraction, 0.01) << blocks << " blocks";
    EXPECT_NEAR(one.a.grad_norm, b.a.grad_norm, 1e-4 * one.a.grad_norm) << blocks << " blocks";
    EXPECT_NEAR(one.c.value_loss, b.c.value_loss, 1e-5 * one.c.value_loss) << blocks;
    EXPECT_NEAR(one.c.clip_fraction, b.c.clip_fraction, 0.01) << blocks << " blocks";
    EXPECT_GT(b.c.clip_fraction, 0.0);  // the clipped term was exercised
    EXPECT_EQ(one.a.minibatches, b.a.minibatches);
    // And the update did move the networks (the comparison is not of two untrained ones).
    const TaskShape shape;
    PpoActor fresh(config(blocks), shape, 3);
    std::vector<float> init(fresh.params().values(),
                            fresh.params().values() + fresh.params().size());
    EXPECT_GT(max_rel_diff(init, b.actor), 1e-3);
  }
}

TEST(PpoUpdateBlocks, TheMemoryEstimateCountsAGradientBufferPerBlock) {
  const TaskShape shape;
  for (int blocks : {1, 2, 5}) {
    const PpoConfig c = config(blocks);
    PpoActor actor(c, shape, 1);
    PpoCritic critic(c, shape, 1);
    EXPECT_EQ(PpoActor::bytes_for(c, shape).held, actor.allocated_bytes());
    EXPECT_EQ(PpoCritic::bytes_for(c, shape).held, critic.allocated_bytes());
    const int64_t per_copy = static_cast<int64_t>(actor.params().size() * sizeof(float));
    EXPECT_EQ(actor.allocated_bytes(), per_copy * (4 + (blocks > 1 ? blocks : 0)));
  }
}

TEST(PpoUpdateBlocks, ConfigRefusesFewerThanOneBlock) {
  PpoConfig c;
  c.update_blocks = 0;
  EXPECT_EQ(c.check(), "update_blocks must be >= 1");
}

}  // namespace
}  // namespace mf::ppo
