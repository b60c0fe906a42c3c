// RL numerics at MAPPO-like sizes: T=25 steps, N=3 agents, E envs (range), obs 18, state 54.
#include <benchmark/benchmark.h>

#include <cstdint>
#include <vector>

#include "operators/rl/minibatch.h"
#include "operators/rl/replay_buffer.h"
#include "operators/rl/rollout_buffer.h"
#include "operators/rl/running_norm.h"

namespace {

mf::rl::RolloutConfig config(int envs) {
  mf::rl::RolloutConfig c;
  c.steps = 25;
  c.envs = envs;
  c.agents = 3;
  c.obs_dim = 18;
  c.state_dim = 54;
  return c;
}

void fill(mf::rl::RolloutBuffer& b) {
  const auto& c = b.config();
  for (int t = 0; t < c.steps; ++t) {
    for (int r = 0; r < c.rows(); ++r) {
      b.values(t)[r] = 0.01f * static_cast<float>((r * 7 + t) % 13);
      b.rewards(t)[r] = -0.1f * static_cast<float>((r + t) % 5);
      b.truncation_values(t)[r] = 0.5f;
    }
    for (int e = 0; e < c.envs; ++e) b.truncated(t)[e] = (t == c.steps - 1) ? 1 : 0;
    b.commit_step();
  }
}

void BM_Gae(benchmark::State& state) {
  mf::rl::RolloutBuffer b(config(static_cast<int>(state.range(0))));
  fill(b);
  for (auto _ : state) {
    b.compute_advantages(0.99f, 0.95f);
    benchmark::DoNotOptimize(b.advantages());
  }
  state.SetItemsProcessed(state.iterations() * b.samples());
}
BENCHMARK(BM_Gae)->Arg(10)->Arg(128)->Arg(1024);

void BM_GaeWithValueNormAndAdvNorm(benchmark::State& state) {
  mf::rl::RolloutBuffer b(config(static_cast<int>(state.range(0))));
  fill(b);
  mf::rl::RunningNorm norm(1, mf::rl::RunningNormOptions::value_norm());
  for (auto _ : state) {
    b.compute_advantages(0.99f, 0.95f, &norm);
    norm.update(b.returns(), b.samples());
    b.normalize_advantages();
    benchmark::DoNotOptimize(b.advantages());
  }
  state.SetItemsProcessed(state.iterations() * b.samples());
}
BENCHMARK(BM_GaeWithValueNormAndAdvNorm)->Arg(10)->Arg(128)->Arg(1024);

void BM_ShuffleAndGatherEpoch(benchmark::State& state) {
  mf::rl::RolloutBuffer b(config(static_cast<int>(state.range(0))));
  fill(b);
  mf::rl::MinibatchSampler sampler(b.samples(), 4);
  mf::rl::RolloutMinibatch mb(b.config(), sampler.max_minibatch_size());
  uint64_t epoch = 0;
  for (auto _ : state) {
    sampler.shuffle(1, 0, epoch++);
    for (int m = 0; m < sampler.minibatch_count(); ++m) b.gather(sampler.minibatch(m), mb);
    benchmark::DoNotOptimize(mb.obs.data());
  }
  state.SetItemsProcessed(state.iterations() * b.samples());
}
BENCHMARK(BM_ShuffleAndGatherEpoch)->Arg(10)->Arg(128)->Arg(1024);

// The report's setting: 10,000 transitions (133 episodes of 75 steps), batch 64.
void BM_ReplaySample64(benchmark::State& state) {
  mf::rl::ReplayConfig c;
  c.capacity = 133;
  c.episode_length = 75;
  c.envs = 1;
  c.agents = 3;
  c.obs_dim = 18;
  mf::rl::ReplayBuffer b(c);
  std::vector<float> obs(3 * 18, 1.0f), rew(3, -1.0f);
  std::vector<int32_t> act(3, 1), term(1, 0);
  for (int k = 0; k < c.capacity; ++k) {
    if (!b.begin_episodes().ok()) return state.SkipWithError("begin_episodes");
    for (int t = 0; t < c.episode_length; ++t)
      (void)b.write_step(t, obs.data(), act.data(), rew.data(), term.data());
    (void)b.write_final(obs.data());
    if (!b.commit().ok()) return state.SkipWithError("commit");
  }
  mf::rl::TransitionBatch batch(c, 64);
  uint64_t u = 0;
  for (auto _ : state) {
    b.sample_transitions(mf::rng::StreamKey::make(1, 2, u++, 0), 64, batch);
    benchmark::DoNotOptimize(batch.obs.data());
  }
  state.SetItemsProcessed(state.iterations() * 64);
}
BENCHMARK(BM_ReplaySample64);

}  // namespace
