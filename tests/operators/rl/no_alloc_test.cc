// The hot paths allocate nothing after construction: a counting global operator new brackets them.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>
#include <vector>

#include "operators/rl/advantage_norm.h"
#include "operators/rl/minibatch.h"
#include "operators/rl/replay_buffer.h"
#include "operators/rl/rollout_buffer.h"
#include "operators/rl/running_norm.h"

namespace {
std::atomic<long> g_allocations{0};
}  // namespace

// GCC's -Wmismatched-new-delete misfires on a replaced global operator new/delete pair.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void* operator new(std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
  std::free(p);
}
#pragma GCC diagnostic pop

namespace mf::rl {
namespace {

TEST(NoAllocation, PpoUpdatePathAllocatesNothingAfterConstruction) {
  RolloutConfig c;
  c.steps = 25;
  c.envs = 8;
  c.agents = 3;
  c.obs_dim = 18;
  c.state_dim = 54;
  RolloutBuffer buf(c);
  RunningNorm vnorm(1, RunningNormOptions::value_norm());
  RunningNorm onorm(c.obs_dim, RunningNormOptions::obs_norm());
  MinibatchSampler sampler(static_cast<int64_t>(c.steps) * c.rows(), 4);
  RolloutMinibatch mb(c, sampler.max_minibatch_size());
  std::vector<float> obs(c.rows() * c.obs_dim, 0.5f), state(c.envs * c.state_dim, 0.1f);
  std::vector<float> v(c.rows(), 0.2f), r(c.rows(), -1.0f), lp(c.rows(), -1.6f);
  std::vector<int32_t> a(c.rows(), 2);
  std::vector<uint8_t> term(c.envs, 0), trunc(c.envs, 0);
  RolloutStep s{obs.data(), state.data(), nullptr,  nullptr,     nullptr,      a.data(),
                lp.data(),  v.data(),     r.data(), term.data(), trunc.data(), v.data()};

  const long before = g_allocations.load();
  for (int t = 0; t < c.steps; ++t) {
    trunc[0] = (t == c.steps - 1) ? 1 : 0;
    onorm.update(obs.data(), c.rows());
    onorm.normalize(obs.data(), obs.data(), c.rows());
    buf.store(s);
  }
  buf.compute_advantages(0.99f, 0.95f, &vnorm);
  vnorm.update(buf.returns(), buf.samples());
  buf.normalize_advantages(true);
  for (int epoch = 0; epoch < 2; ++epoch) {
    sampler.shuffle(1, 0, epoch);
    for (int m = 0; m < sampler.minibatch_count(); ++m) buf.gather(sampler.minibatch(m), mb);
  }
  buf.clear();
  EXPECT_EQ(g_allocations.load() - before, 0);
}

TEST(NoAllocation, ReplayWriteAndSampleAllocateNothing) {
  ReplayConfig c;
  c.capacity = 12;
  c.episode_length = 5;
  c.envs = 4;
  c.agents = 3;
  c.obs_dim = 18;
  ReplayBuffer b(c);
  TransitionBatch transitions(c, 64);
  EpisodeBatch episodes(c, 8);
  std::vector<float> obs(4 * 3 * 18, 1.0f), rew(4 * 3, -1.0f);
  std::vector<int32_t> act(4 * 3, 1), term(4, 0);
  auto write = [&] {
    ASSERT_TRUE(b.begin_episodes().ok());
    for (int t = 0; t < c.episode_length; ++t)
      ASSERT_TRUE(b.write_step(t, obs.data(), act.data(), rew.data(), term.data()).ok());
    ASSERT_TRUE(b.write_final(obs.data()).ok());
    ASSERT_TRUE(b.commit().ok());
  };
  write();  // the first write allocates the storage
  const long before = g_allocations.load();
  for (int k = 0; k < 10; ++k) {
    write();
    b.sample_transitions(rng::StreamKey::make(1, 2, static_cast<uint64_t>(k), 0), 64, transitions);
    b.sample_episodes(rng::StreamKey::make(1, 3, static_cast<uint64_t>(k), 0), 8, episodes);
  }
  EXPECT_EQ(g_allocations.load() - before, 0);
}

}  // namespace
}  // namespace mf::rl
