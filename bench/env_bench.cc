// simple_spread_v3 throughput. BM_EnvStep: one thread, the whole batch in fixed 256-env blocks,
// per block: counter-based random actions, step_rows, observe_rows (resets when truncated).
// BM_EnvThreads: run_env_bench (TBB task_arena(threads), parallel_for over the same blocks).
// items_per_second / env_steps_per_s = env-steps (all N agents act once) per second.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <vector>

#include "bench/env_workload.h"
#include "operators/env/simple_spread.h"

namespace {

using mf::bench::kBenchBlockEnvs;

void BM_EnvStep(benchmark::State& state) {
  const int envs = static_cast<int>(state.range(0));
  const int agents = static_cast<int>(state.range(1));
  mf::env::SpreadConfig cfg;
  cfg.agents = agents;
  cfg.envs = envs;
  mf::env::SimpleSpread env(cfg);
  std::vector<int32_t> actions(static_cast<size_t>(envs) * agents);
  std::vector<float> obs(static_cast<size_t>(envs) * agents * env.obs_dim());
  uint64_t episode = 0;
  int t = 0;
  env.reset(1, episode);
  for (auto _ : state) {
    if (t == cfg.max_cycles) {
      ++episode;
      t = 0;
    }
    for (int lo = 0; lo < envs; lo += kBenchBlockEnvs) {
      const int hi = std::min(envs, lo + kBenchBlockEnvs);
      if (t == 0) env.reset_rows(lo, hi, 1, episode);
      mf::bench::draw_random_actions(agents, lo, hi, 1, episode, t, actions.data());
      env.step_rows(lo, hi, actions.data());
      env.observe_rows(lo, hi, obs.data());
    }
    ++t;
    benchmark::DoNotOptimize(obs.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * envs);
}
BENCHMARK(BM_EnvStep)
    ->ArgNames({"envs", "agents"})
    ->ArgsProduct({{1, 64, 1024, 16384}, {3, 10, 30}});

void BM_EnvThreads(benchmark::State& state) {
  const int envs = static_cast<int>(state.range(0));
  const int agents = static_cast<int>(state.range(1));
  const int threads = static_cast<int>(state.range(2));
  double rate = 0.0;
  for (auto _ : state) {
    const mf::bench::EnvBenchResult r = mf::bench::run_env_bench(agents, envs, threads, 1.0);
    rate = r.env_steps_per_s;
    state.counters["cpu_ns_per_env_step"] = r.cpu_ns_per_env_step;
    benchmark::DoNotOptimize(r.checksum);
  }
  state.counters["env_steps_per_s"] = rate;
}
BENCHMARK(BM_EnvThreads)
    ->ArgNames({"envs", "agents", "threads"})
    ->ArgsProduct({{1, 64, 1024, 16384}, {3, 10, 30}, {1, 2}})
    ->Iterations(1)
    ->Unit(benchmark::kSecond);

}  // namespace
