#include "operators/rl/replay_buffer.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <vector>

namespace mf::rl {
namespace {

ReplayConfig config(int capacity) {
  ReplayConfig c;
  c.capacity = capacity;
  c.agents = 2;
  c.obs_dim = 3;
  c.state_dim = 4;
  return c;
}

// Pushes `envs` transitions whose every field encodes the transition id `first + e`.
void push_tagged(ReplayBuffer& b, int envs, int first) {
  const auto& c = b.config();
  std::vector<float> obs(envs * c.agents * c.obs_dim), next(obs.size());
  std::vector<float> st(envs * c.state_dim), nst(st.size()), rew(envs * c.agents);
  std::vector<int32_t> act(envs * c.agents);
  std::vector<uint8_t> term(envs);
  for (int e = 0; e < envs; ++e) {
    const int id = first + e;
    for (int i = 0; i < c.agents; ++i) {
      for (int d = 0; d < c.obs_dim; ++d) {
        obs[(e * c.agents + i) * c.obs_dim + d] = static_cast<float>(id);
        next[(e * c.agents + i) * c.obs_dim + d] = static_cast<float>(id) + 0.5f;
      }
      act[e * c.agents + i] = id * 10 + i;
      rew[e * c.agents + i] = -static_cast<float>(id);
    }
    for (int d = 0; d < c.state_dim; ++d) {
      st[e * c.state_dim + d] = static_cast<float>(id) + 0.25f;
      nst[e * c.state_dim + d] = static_cast<float>(id) + 0.75f;
    }
    term[e] = (id % 7 == 0) ? 1 : 0;
  }
  b.push(envs, obs.data(), st.data(), act.data(), rew.data(), next.data(), nst.data(), term.data());
}

TEST(ReplayBuffer, RingWrapsAroundOverwritingOldest) {
  ReplayBuffer b(config(5));
  push_tagged(b, 3, 0);  // ids 0..2
  EXPECT_EQ(b.size(), 3);
  push_tagged(b, 4, 3);  // ids 3..6: 5 and 6 overwrite slots 0 and 1
  EXPECT_EQ(b.size(), 5);
  EXPECT_EQ(b.total_pushed(), 7);
  EXPECT_EQ(b.next_slot(), 2);
  const int expected_id[5] = {5, 6, 2, 3, 4};
  for (int s = 0; s < 5; ++s) {
    EXPECT_EQ(b.obs(s)[0], static_cast<float>(expected_id[s])) << s;
    EXPECT_EQ(b.actions(s)[1], expected_id[s] * 10 + 1) << s;
  }
}

TEST(ReplayBuffer, GatherReturnsWholeTransitionsConsistently) {
  ReplayBuffer b(config(16));
  push_tagged(b, 10, 0);
  ReplayBatch batch(b.config(), 4);
  const int32_t slots[3] = {7, 0, 7};
  b.gather(slots, 3, batch);
  ASSERT_EQ(batch.rows, 3);
  for (int k = 0; k < 3; ++k) {
    const float id = static_cast<float>(slots[k]);
    for (int i = 0; i < 2; ++i) {
      for (int d = 0; d < 3; ++d) {
        EXPECT_EQ(batch.obs(k * 2 + i, d), id);
        EXPECT_EQ(batch.next_obs(k * 2 + i, d), id + 0.5f);
      }
      EXPECT_EQ(batch.actions[k * 2 + i], slots[k] * 10 + i);
      EXPECT_EQ(batch.rewards(k * 2 + i), -id);
    }
    EXPECT_EQ(batch.state(k, 3), id + 0.25f);
    EXPECT_EQ(batch.next_state(k, 0), id + 0.75f);
    EXPECT_EQ(batch.terminated(k), slots[k] % 7 == 0 ? 1.0f : 0.0f);
  }
}

TEST(ReplayBuffer, SamplingIsDeterministicByKeyAndDiffersByUpdate) {
  ReplayBuffer b(config(100));
  push_tagged(b, 100, 0);
  ReplayBatch x(b.config(), 64), y(b.config(), 64);
  b.sample(3, 17, 64, x);
  b.sample(3, 17, 64, y);
  EXPECT_EQ(x.slots, y.slots);
  b.sample(3, 18, 64, y);
  EXPECT_NE(x.slots, y.slots);
}

TEST(ReplayBuffer, SamplesOnlyValidSlotsBeforeFull) {
  ReplayBuffer b(config(1000));
  push_tagged(b, 13, 0);
  ReplayBatch batch(b.config(), 64);
  for (int u = 0; u < 50; ++u) {
    b.sample(1, u, 64, batch);
    for (int32_t s : batch.slots) {
      ASSERT_GE(s, 0);
      ASSERT_LT(s, 13);
    }
  }
}

// Chi-square over 20 slots, 2,000 batches of 64 draws (fixed seed).
TEST(ReplayBuffer, SamplingIsUniformOverStoredTransitions) {
  const int n = 20;
  ReplayBuffer b(config(n));
  push_tagged(b, n + 7, 0);  // wrapped
  ReplayBatch batch(b.config(), 64);
  std::vector<int> count(n, 0);
  const int updates = 2000;
  for (int u = 0; u < updates; ++u) {
    b.sample(11, u, 64, batch);
    for (int32_t s : batch.slots) ++count[s];
  }
  const double expected = updates * 64.0 / n;
  double chi2 = 0.0;
  for (int c : count) chi2 += (c - expected) * (c - expected) / expected;
  EXPECT_LT(chi2, 43.82);  // p = 0.001 for 19 degrees of freedom
}

TEST(ReplayBuffer, SamplingEmptyBufferYieldsNoRowsAndBatchIsClamped) {
  ReplayBuffer b(config(10));
  ReplayBatch batch(b.config(), 8);
  batch.rows = 5;
  b.sample(1, 0, 8, batch);
  EXPECT_EQ(batch.rows, 0);
  push_tagged(b, 3, 0);
  b.sample(1, 0, 100, batch);
  EXPECT_EQ(batch.rows, 8);
}

TEST(ReplayConfig, RejectsBadSizes) {
  ReplayConfig c = config(0);
  EXPECT_FALSE(c.check().empty());
  c.capacity = 10;
  EXPECT_TRUE(c.check().empty());
}

}  // namespace
}  // namespace mf::rl
