// Multi-threaded simple_spread_v3 throughput: the loop `marlflow bench env` and bench/env_bench.cc
// time (compiled into both, linked into no library). Per iteration every fixed-size env block
// (independent of the thread count) draws random discrete actions from the counter-based stream
// "bench.actions", steps and observes; truncated envs are reset (counter-based) as part of the
// loop.
#pragma once

#include <cstdint>
#include <string>

namespace mf::bench {

// Envs per parallel block: fixed, never derived from the thread count. 1024 rather than the
// executor's default block_rows (256): at E = 16384, N = 3 the per-block hand-off costs ~9 % at
// 256 (3.95e7 vs 4.3e7 env-steps/s on 2 threads, docs/performance.md).
inline constexpr int kBenchBlockEnvs = 1024;

struct EnvBenchResult {
  int agents = 0;
  int envs = 0;
  int threads = 0;
  double seconds = 0.0;   // measured wall time
  int64_t env_steps = 0;  // env-steps done in that time (one = all N agents act once)
  double env_steps_per_s = 0.0;
  double ns_per_env_step = 0.0;      // wall time per env-step (not per core)
  double cpu_seconds = 0.0;          // process CPU time (all threads) over the same interval
  double cpu_ns_per_env_step = 0.0;  // CPU cost per env-step; robust when the machine is loaded
  double checksum = 0.0;             // sum of rewards of the last step (keeps the work observable)
};

// Counter-based random discrete actions for env rows [begin, end): actions[e*N + i] =
// StreamKey::make(seed, stream_id("bench.actions"), episode, step).below(5, e, i, 0).
void draw_random_actions(int agents, int begin, int end, uint64_t seed, uint64_t episode,
                         uint64_t step, int32_t* actions);

// Runs for about `seconds` (at least one full episode of 25 steps) after a short warm-up.
EnvBenchResult run_env_bench(int agents, int envs, int threads, double seconds);

// The last line `marlflow bench env --json` prints.
std::string env_bench_json(const EnvBenchResult& r);

}  // namespace mf::bench
