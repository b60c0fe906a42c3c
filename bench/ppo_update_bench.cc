// The PPO update of pipelines/mappo_converge.json (32 envs x 25 steps x 3 agents, 5 epochs x 4
// minibatches, hidden 2 x 64, centralised critic on 57 inputs), the actor's update beside the
// critic's as the executor runs them, and each alone, in a TBB arena of 1 or 2 threads: what the
// update phase alone gains from the second core, and how unequal the two updates are. Run with
// --benchmark_repetitions=R --benchmark_enable_random_interleaving=true so that every variant
// sees the same moments of a noisy host.
#include <benchmark/benchmark.h>
#include <tbb/task_arena.h>
#include <tbb/task_group.h>

#include <cstdint>

#include "bench/ppo_workload.h"
#include "operators/ppo/actor.h"
#include "operators/ppo/critic.h"
#include "operators/rl/rollout_buffer.h"

namespace {

constexpr int kSteps = 25, kEnvs = 32;

// Args: threads, which (0: the actor's update beside the critic's, 1: the actor's alone, 2: the
// critic's alone).
void BM_PpoUpdate(benchmark::State& state) {
  const int threads = static_cast<int>(state.range(0));
  const int64_t which = state.range(1);
  mf::ppo::PpoConfig c;
  c.epochs = 5;
  c.minibatches = 4;
  const mf::ppo::TaskShape shape;  // N = 3, 18-float observations, 54-float state, 5 actions
  mf::ppo::PpoActor actor(c, shape, 1);
  mf::ppo::PpoCritic critic(c, shape, 1);
  mf::rl::RolloutBuffer b(
      mf::rl::RolloutConfig{kSteps, kEnvs, shape.agents, actor.input_dim(), 0, critic.input_dim()});
  mf::bench::fill_random_rollout(b, actor, 5);
  tbb::task_arena arena(threads);
  uint64_t update = 0;
  for (auto _ : state) {
    arena.execute([&] {
      tbb::task_group g;
      if (which != 2) g.run([&] { benchmark::DoNotOptimize(actor.train(b, 11, update)); });
      if (which != 1) g.run([&] { benchmark::DoNotOptimize(critic.train(b, 11, update)); });
      g.wait();
    });
    ++update;
  }
  state.counters["updates_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_PpoUpdate)
    ->ArgNames({"threads", "which"})
    ->Args({1, 1})
    ->Args({1, 2})
    ->Args({1, 0})
    ->Args({2, 0})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
