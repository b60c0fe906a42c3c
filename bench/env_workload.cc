#include "bench/env_workload.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/partitioner.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <sstream>
#include <vector>

#include "base/counter_rng.h"
#include "operators/env/simple_spread.h"

namespace mf::bench {
namespace {
double process_cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}
}  // namespace

namespace {
// kN > 0: agent loop unrolled at compile time so the env loop vectorises.
template <int kN>
void draw_actions_kernel(int agents, int begin, int end, const rng::StreamKey key,
                         int32_t* __restrict actions) {
  const int n = kN > 0 ? kN : agents;
  for (int e = begin; e < end; ++e) {
    for (int i = 0; i < n; ++i) {
      actions[static_cast<size_t>(e) * n + i] =
          static_cast<int32_t>(key.below(env::kActions, e, i, 0));
    }
  }
}
}  // namespace

void draw_random_actions(int agents, int begin, int end, uint64_t seed, uint64_t episode,
                         uint64_t step, int32_t* actions) {
  static const uint64_t kStream = rng::stream_id("bench.actions");
  const rng::StreamKey key = rng::StreamKey::make(seed, kStream, episode, step);
  switch (agents) {
    case 3:
      draw_actions_kernel<3>(agents, begin, end, key, actions);
      break;
    case 4:
      draw_actions_kernel<4>(agents, begin, end, key, actions);
      break;
    case 5:
      draw_actions_kernel<5>(agents, begin, end, key, actions);
      break;
    case 6:
      draw_actions_kernel<6>(agents, begin, end, key, actions);
      break;
    default:
      draw_actions_kernel<0>(agents, begin, end, key, actions);
      break;
  }
}

EnvBenchResult run_env_bench(int agents, int envs, int threads, double seconds) {
  env::SpreadConfig cfg;
  cfg.agents = agents;
  cfg.envs = envs;
  cfg.max_cycles = 25;
  env::SimpleSpread env(cfg);
  const size_t en = static_cast<size_t>(envs) * agents;
  std::vector<int32_t> actions(en, 0);
  std::vector<float> obs(en * env.obs_dim(), 0.0f);
  const uint64_t seed = 1;
  const int blocks = (envs + kBenchBlockEnvs - 1) / kBenchBlockEnvs;

  tbb::task_arena arena(threads);
  uint64_t episode = 0;
  int t = 0;
  // One env-step for every env; all envs run in lockstep, so they truncate together.
  auto one_step = [&] {
    if (t == cfg.max_cycles) {
      ++episode;
      t = 0;
    }
    const bool fresh = t == 0;
    const uint64_t ep = episode, st = static_cast<uint64_t>(t);
    tbb::parallel_for(
        tbb::blocked_range<int>(0, blocks, 1),
        [&](const tbb::blocked_range<int>& r) {
          for (int b = r.begin(); b < r.end(); ++b) {
            const int lo = b * kBenchBlockEnvs, hi = std::min(envs, lo + kBenchBlockEnvs);
            if (fresh) env.reset_rows(lo, hi, seed, ep);
            draw_random_actions(agents, lo, hi, seed, ep, st, actions.data());
            env.step_rows(lo, hi, actions.data());
            env.observe_rows(lo, hi, obs.data());
          }
        },
        tbb::simple_partitioner());
    ++t;
  };

  EnvBenchResult res;
  res.agents = agents;
  res.envs = envs;
  res.threads = threads;
  arena.execute([&] {
    using Clock = std::chrono::steady_clock;
    const auto warm_end = Clock::now() + std::chrono::duration<double>(std::min(0.2, seconds));
    while (Clock::now() < warm_end) one_step();
    int64_t iters = 0;
    const auto start = Clock::now();
    const double cpu_start = process_cpu_seconds();
    double elapsed = 0.0;
    // Check the clock every few iterations so small E does not measure the clock.
    const int64_t stride = std::max<int64_t>(1, 4096 / envs);
    do {
      for (int64_t k = 0; k < stride; ++k) one_step();
      iters += stride;
      elapsed = std::chrono::duration<double>(Clock::now() - start).count();
    } while (elapsed < seconds || iters < cfg.max_cycles);
    res.seconds = elapsed;
    res.cpu_seconds = process_cpu_seconds() - cpu_start;
    res.env_steps = iters * envs;
  });
  res.env_steps_per_s = static_cast<double>(res.env_steps) / res.seconds;
  res.ns_per_env_step = 1e9 * res.seconds / static_cast<double>(res.env_steps);
  res.cpu_ns_per_env_step = 1e9 * res.cpu_seconds / static_cast<double>(res.env_steps);
  for (size_t q = 0; q < en; ++q) res.checksum += env.rewards()[q];
  return res;
}

std::string env_bench_json(const EnvBenchResult& r) {
  std::ostringstream s;
  s.precision(6);
  s << "{\"bench\": \"env\", \"agents\": " << r.agents << ", \"envs\": " << r.envs
    << ", \"threads\": " << r.threads << ", \"env_steps_per_s\": " << std::fixed
    << r.env_steps_per_s << "}";
  return s.str();
}

}  // namespace mf::bench
