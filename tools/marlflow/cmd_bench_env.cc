// marlflow bench env: simple_spread_v3 env-steps/s (random actions, step, observe) on T threads.
#include <iostream>

#include "bench/env_workload.h"
#include "tools/marlflow/commands.h"

namespace mf::cli {

void add_bench_env_command(CLI::App& app) {
  auto agents = std::make_shared<int>(3);
  auto envs = std::make_shared<int>(16384);
  auto threads = std::make_shared<int>(2);
  auto seconds = std::make_shared<double>(2.0);
  auto json = std::make_shared<bool>(false);
  CLI::App* cmd = bench_command(app)->add_subcommand(
      "env", "simple_spread_v3 env-steps/s: counter-based random actions, step, observe");
  cmd->add_option("--agents", *agents, "agents N")->check(CLI::Range(1, 1000));
  cmd->add_option("--envs", *envs, "vectorised envs E")->check(CLI::Range(1, 1 << 24));
  cmd->add_option("--threads", *threads, "TBB arena threads")->check(CLI::Range(1, 256));
  cmd->add_option("--seconds", *seconds, "timed duration")->check(CLI::Range(0.01, 3600.0));
  cmd->add_flag("--json", *json, "end with a JSON summary line");
  cmd->callback([agents, envs, threads, seconds, json] {
    const bench::EnvBenchResult r = bench::run_env_bench(*agents, *envs, *threads, *seconds);
    std::cout << "env simple_spread_v3 N=" << r.agents << " E=" << r.envs
              << " threads=" << r.threads << ": " << r.env_steps_per_s << " env-steps/s, "
              << r.ns_per_env_step << " ns per env-step (wall), " << r.cpu_ns_per_env_step
              << " ns CPU per env-step, " << r.env_steps << " env-steps in " << r.seconds << " s\n";
    if (*json) std::cout << bench::env_bench_json(r) << "\n";
  });
}

}  // namespace mf::cli
