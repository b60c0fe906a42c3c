#include "operators/rl/rollout_buffer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>
#include <vector>

#include "operators/rl/gae.h"
#include "operators/rl/minibatch.h"
#include "operators/rl/running_norm.h"

namespace mf::rl {
namespace {

RolloutConfig small_config() {
  RolloutConfig c;
  c.steps = 5;
  c.envs = 2;
  c.agents = 3;
  c.obs_dim = 4;
  c.state_dim = 6;
  c.critic_dim = 2;
  c.actor_hidden_dim = 3;
  return c;
}

// Value identifying (t, row, column) so gathers can be checked exactly.
float tag(int t, int row, int col) {
  return static_cast<float>(t * 1000 + row * 10 + col);
}

void fill(RolloutBuffer& b, int steps = -1) {
  const auto& c = b.config();
  const int R = c.rows();
  std::vector<float> obs(R * c.obs_dim), state(c.envs * c.state_dim), critic(R * c.critic_dim),
      hidden(R * c.actor_hidden_dim), logp(R), val(R), rew(R), tv(R);
  std::vector<int32_t> act(R);
  std::vector<uint8_t> term(c.envs, 0), trunc(c.envs, 0);
  if (steps < 0) steps = c.steps;
  for (int t = 0; t < steps; ++t) {
    for (int r = 0; r < R; ++r) {
      for (int d = 0; d < c.obs_dim; ++d) obs[r * c.obs_dim + d] = tag(t, r, d);
      for (int d = 0; d < c.critic_dim; ++d) critic[r * c.critic_dim + d] = -tag(t, r, d);
      for (int d = 0; d < c.actor_hidden_dim; ++d)
        hidden[r * c.actor_hidden_dim + d] = tag(t, r, d) + 0.5f;
      act[r] = (t + r) % 5;
      logp[r] = -0.1f * static_cast<float>(r + t);
      val[r] = 0.01f * static_cast<float>(t * R + r);
      rew[r] = (r % 2 == 0) ? 1.0f : -0.5f;
      tv[r] = 0.3f;
    }
    for (int e = 0; e < c.envs; ++e) {
      for (int d = 0; d < c.state_dim; ++d) state[e * c.state_dim + d] = tag(t, e, d) + 0.25f;
      trunc[e] = (t == 2 && e == 1) ? 1 : 0;
    }
    RolloutStep s;
    s.obs = obs.data();
    s.state = state.data();
    s.critic_input = critic.data();
    s.actor_hidden = hidden.data();
    s.actions = act.data();
    s.log_probs = logp.data();
    s.values = val.data();
    s.rewards = rew.data();
    s.terminated = term.data();
    s.truncated = trunc.data();
    s.truncation_values = tv.data();
    ASSERT_TRUE(b.store(s));
  }
  for (int r = 0; r < R; ++r) b.last_values()[r] = 0.7f;
}

TEST(RolloutConfig, RejectsNonPositiveSizes) {
  RolloutConfig c = small_config();
  EXPECT_TRUE(c.check().empty());
  c.envs = 0;
  EXPECT_NE(c.check().find("envs"), std::string::npos);
}

// The memory estimate (validation, before anything opens) is what the constructor allocates, with
// and without the optional parts; a size beyond int64 saturates.
TEST(RolloutBuffer, BytesForIsWhatTheConstructorAllocates) {
  RolloutConfig plain = small_config();
  plain.state_dim = plain.critic_dim = plain.actor_hidden_dim = 0;
  RolloutConfig full = small_config();
  full.critic_hidden_dim = 5;
  for (const RolloutConfig& c : {small_config(), plain, full}) {
    RolloutBuffer b(c);
    EXPECT_EQ(b.bytes(), RolloutBuffer::bytes_for(c)) << c.state_dim << " " << c.critic_dim;
  }
  EXPECT_LT(RolloutBuffer::bytes_for(plain), RolloutBuffer::bytes_for(full));
  RolloutConfig huge = small_config();
  huge.steps = 1 << 30;
  huge.envs = 1 << 20;
  huge.agents = 64;
  huge.state_dim = 6 * 64 * 64;
  huge.critic_dim = 6 * 64 * 64;
  EXPECT_EQ(RolloutBuffer::bytes_for(huge), std::numeric_limits<int64_t>::max());
}

TEST(RolloutBuffer, StoreFillsStepsInOrderUntilFull) {
  RolloutBuffer b(small_config());
  EXPECT_EQ(b.steps_stored(), 0);
  fill(b);
  EXPECT_TRUE(b.full());
  EXPECT_EQ(b.samples(), 5 * 6);
  EXPECT_EQ(b.obs(3)[2 * 4 + 1], tag(3, 2, 1));
  EXPECT_EQ(b.state(4)[1 * 6 + 5], tag(4, 1, 5) + 0.25f);
  EXPECT_EQ(b.truncated(2)[1], 1);
  EXPECT_EQ(b.truncated(2)[0], 0);
  EXPECT_EQ(b.critic_hidden(0), nullptr);  // not configured
  RolloutStep extra;
  EXPECT_FALSE(b.store(extra));  // full: refused, nothing read
  EXPECT_EQ(b.steps_stored(), 5);
  b.clear();
  EXPECT_EQ(b.steps_stored(), 0);
}

TEST(RolloutBuffer, GatherPicksSampleRowsAndTheirEnvStateRow) {
  RolloutBuffer b(small_config());
  fill(b);
  b.compute_advantages(0.99f, 0.95f);
  const std::vector<int32_t> idx = {29, 0, 13, 7};
  RolloutMinibatch mb(b.config(), 8);
  b.gather(idx, mb);
  ASSERT_EQ(mb.rows, 4);
  for (int k = 0; k < 4; ++k) {
    const int s = idx[k], t = s / 6, r = s % 6, e = r / 3;
    for (int d = 0; d < 4; ++d) EXPECT_EQ(mb.obs(k, d), tag(t, r, d));
    for (int d = 0; d < 6; ++d) EXPECT_EQ(mb.state(k, d), tag(t, e, d) + 0.25f);
    for (int d = 0; d < 2; ++d) EXPECT_EQ(mb.critic_input(k, d), -tag(t, r, d));
    for (int d = 0; d < 3; ++d) EXPECT_EQ(mb.actor_hidden(k, d), tag(t, r, d) + 0.5f);
    EXPECT_EQ(mb.actions[k], (t + r) % 5);
    EXPECT_EQ(mb.values(k), b.values(t)[r]);
    EXPECT_EQ(mb.advantages(k), b.advantages()[s]);
    EXPECT_EQ(mb.returns(k), b.returns()[s]);
  }
}

TEST(RolloutBuffer, GatherEnvStatesIndexesEnvSamples) {
  RolloutBuffer b(small_config());
  fill(b);
  EXPECT_EQ(b.env_samples(), 10);
  MinibatchSampler sampler(b.env_samples(), 2);
  sampler.shuffle(4, 1, 0);
  const auto idx = sampler.minibatch(1);
  std::vector<float> dst(idx.size() * 6);
  b.gather_env_states(idx, dst.data());
  for (size_t k = 0; k < idx.size(); ++k) {
    const int t = idx[k] / 2, e = idx[k] % 2;
    for (int d = 0; d < 6; ++d) EXPECT_EQ(dst[k * 6 + d], tag(t, e, d) + 0.25f);
  }
}

TEST(RolloutBuffer, AdvantagesMatchGaeOnStoredArraysWithPerEnvFlags) {
  RolloutBuffer b(small_config());
  fill(b);
  b.compute_advantages(0.9f, 0.8f);
  // Same problem through compute_gae directly.
  const int T = 5, R = 6;
  std::vector<float> rew(T * R), val(T * R), tv(T * R, 0.3f), last(R, 0.7f), adv(T * R);
  std::vector<uint8_t> term(T * 2, 0), trunc(T * 2, 0);
  for (int t = 0; t < T; ++t) {
    for (int r = 0; r < R; ++r) {
      rew[t * R + r] = b.rewards(t)[r];
      val[t * R + r] = b.values(t)[r];
    }
  }
  trunc[2 * 2 + 1] = 1;
  GaeInput in{T, R, 3, rew.data(), val.data(), tv.data(), last.data(), term.data(), trunc.data()};
  compute_gae(in, 0.9f, 0.8f, adv.data(), nullptr);
  for (int i = 0; i < T * R; ++i) EXPECT_EQ(b.advantages()[i], adv[i]) << i;
  // Env 1 truncated at step 2: its rows at step 2 bootstrap from 0.3.
  EXPECT_FLOAT_EQ(b.advantages()[2 * R + 4], rew[2 * R + 4] + 0.9f * 0.3f - val[2 * R + 4]);
}

TEST(RolloutBuffer, ValueNormDenormalisesValuesBeforeGae) {
  RolloutBuffer b(small_config());
  fill(b);
  RunningNorm norm(1, RunningNormOptions::value_norm());
  const std::vector<float> targets = {3.0f, 5.0f, -1.0f, 10.0f};
  norm.update(targets.data(), 4);
  b.compute_advantages(0.9f, 0.8f, &norm);
  std::vector<float> with_norm(b.advantages(), b.advantages() + b.samples());
  std::vector<float> ret_norm(b.returns(), b.returns() + b.samples());
  // Reference: denormalise by hand, store in a second buffer, no norm.
  RolloutBuffer c(small_config());
  fill(c);
  for (int t = 0; t < 5; ++t) {
    norm.denormalize(c.values(t), c.values(t), 6);
    norm.denormalize(c.truncation_values(t), c.truncation_values(t), 6);
  }
  norm.denormalize(c.last_values(), c.last_values(), 6);
  c.compute_advantages(0.9f, 0.8f);
  for (int i = 0; i < 30; ++i) {
    EXPECT_FLOAT_EQ(with_norm[i], c.advantages()[i]) << i;
    EXPECT_FLOAT_EQ(ret_norm[i], c.returns()[i]) << i;
  }
  // Stored values stay in critic scale.
  EXPECT_FLOAT_EQ(b.values(1)[2], 0.01f * 8.0f);
}

TEST(RolloutBuffer, ComputeReturnsEqualsGaeWithLambdaOne) {
  RolloutBuffer b(small_config());
  fill(b);
  b.compute_advantages(0.95f, 1.0f);
  std::vector<float> adv(b.advantages(), b.advantages() + 30), ret(b.returns(), b.returns() + 30);
  b.compute_returns(0.95f);
  for (int i = 0; i < 30; ++i) {
    EXPECT_NEAR(b.returns()[i], ret[i], 1e-5) << i;
    EXPECT_NEAR(b.advantages()[i], adv[i], 1e-5) << i;
  }
}

TEST(RolloutBuffer, PartialBufferUsesStoredStepsOnly) {
  RolloutConfig c = small_config();
  c.steps = 8;
  RolloutBuffer b(c);
  fill(b, 5);  // 5 of 8 steps
  EXPECT_FALSE(b.full());
  b.compute_advantages(0.9f, 0.9f);
  EXPECT_EQ(b.advantages_matrix().rows(), 5);
  // Last stored step bootstraps from last_values (0.7).
  EXPECT_FLOAT_EQ(b.advantages()[4 * 6 + 0], 1.0f + 0.9f * 0.7f - b.values(4)[0]);
}

TEST(RolloutBuffer, SamplerMinibatchesCoverEverySampleOnce) {
  RolloutBuffer b(small_config());
  fill(b);
  b.compute_advantages(0.99f, 0.95f);
  MinibatchSampler sampler(b.samples(), 4);
  sampler.shuffle(1, 0, 0);
  RolloutMinibatch mb(b.config(), sampler.max_minibatch_size());
  std::vector<int> seen(b.samples(), 0);
  for (int m = 0; m < sampler.minibatch_count(); ++m) {
    b.gather(sampler.minibatch(m), mb);
    for (int64_t k = 0; k < mb.rows; ++k) {
      // Recover the sample from its obs tag.
      const int v = static_cast<int>(mb.obs(k, 0));
      const int s = (v / 1000) * 6 + (v % 1000) / 10;
      ++seen[s];
    }
  }
  for (int s = 0; s < b.samples(); ++s) EXPECT_EQ(seen[s], 1) << s;
}

}  // namespace
}  // namespace mf::rl
