// Training throughput of the plain PPO loop (operators/ppo/trainer.h): one iteration = one
// 25-step episode in each of 128 envs (N = 3) plus one PPO update (epochs x minibatches).
// Counter env_steps/s includes the update. Args: threads, epochs, critic (0 MAPPO, 1 IPPO).
#include <benchmark/benchmark.h>

#include "operators/ppo/trainer.h"

namespace {

void BM_PpoTrainIteration(benchmark::State& state) {
  mf::ppo::TrainConfig c;
  c.threads = static_cast<int>(state.range(0));
  c.ppo.epochs = static_cast<int>(state.range(1));
  c.ppo.critic =
      state.range(2) ? mf::ppo::CriticKind::kIndependent : mf::ppo::CriticKind::kCentralised;
  c.ppo.minibatches = 4;
  c.envs = 128;
  c.max_cycles = 25;
  mf::ppo::PpoTrainer trainer(c);
  trainer.iterate();  // warm-up: first-use allocations
  for (auto _ : state) {
    mf::ppo::IterationStats st = trainer.iterate();
    benchmark::DoNotOptimize(st.mean.raw_return);
  }
  const double steps = static_cast<double>(c.envs) * c.max_cycles;
  state.counters["env_steps/s"] = benchmark::Counter(
      steps * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

BENCHMARK(BM_PpoTrainIteration)
    ->ArgNames({"threads", "epochs", "ippo"})
    ->Args({1, 5, 0})
    ->Args({2, 5, 0})
    ->Args({1, 10, 0})
    ->Args({2, 10, 0})
    ->Args({1, 5, 1})
    ->Args({2, 5, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
