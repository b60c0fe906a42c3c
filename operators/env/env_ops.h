// Graph wrappers of the simple_spread environment (target mf_env_ops): the env.simple_spread
// resource and the env.reset, env.observe and env.step operators. Thin: the numeric work is
// mf::env::SimpleSpread; these classes only map ports, params and row blocks onto it.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "graph/collective.h"
#include "graph/env_shape.h"
#include "graph/registry.h"
#include "graph/report.h"
#include "graph/resource.h"
#include "operators/env/simple_spread.h"

namespace mf {

// Registers env.simple_spread (resource), env.reset, env.observe and env.step.
Status register_env_operators(Registry& registry);

// The EnvShape of a simple_spread env with `config`: the observation row of agent i exactly as
// SimpleSpread::observe_rows writes it (6N floats): own velocity [2], own position [2],
// landmark offsets l_k - p_i [2] x N, other agents' offsets p_j - p_i [2] x (N - 1) (j != i in
// index order), other agents' communication [2] x (N - 1) (silent agents: zeros); the state is
// every agent's row (6N^2); actions are 5 discrete, or 5 floats in [0, 1] when continuous.
EnvShape simple_spread_shape(const env::SpreadConfig& config);

// Resource "env.simple_spread": one vectorised SimpleSpread of `envs` x `agents`.
// State dict: doubles are stored bit-exactly as pairs of i32 words ("agent_pos", "agent_vel",
// "landmark_pos": i32 [E, N, 2, 2]), plus "step_count" and "ready" (i32 [E]) and the scalar
// "local_ratio", and the counters "env_steps" / "agent_steps" (ints).
// CounterSource: env_steps = env rows stepped (every agent of one env acting once), agent_steps =
// env_steps x agents, episodes = env_steps / max_cycles (simple_spread only truncates); counted
// per env row by env.step (no shared counter on the hot path).
// Provides mf.env_shape (simple_spread_shape of its parameters) and mf.counter_source.
class SimpleSpreadResource : public Resource, public CounterSource, public EnvRowsState {
 public:
  Status open(const ResourceContext& ctx) override;
  Status save_state(StateDict& out) const override;
  Status load_state(const StateDict& in) override;
  // The tensor bytes save_state writes for a config (validation's memory estimate).
  static int64_t saved_bytes(const env::SpreadConfig& c);
  const void* find_interface(std::string_view id) const override;
  const EnvShape& shape() const { return shape_; }

  env::SimpleSpread& env() { return *env_; }
  const env::SimpleSpread& env() const { return *env_; }
  bool is_open() const { return env_ != nullptr; }

  void add_counters(std::map<std::string, int64_t>& out) const override;
  // Data-parallel checkpoints: every tensor of save_state has one row per env; "envs" and
  // "env_steps" add up over the ranks (rank_part gives the whole count to the rank of env 0);
  // the rest is the same on every rank.
  Result<StateDict> merge_ranks(const std::vector<StateDict>& ranks) const override;
  Result<StateDict> rank_part(const StateDict& job) const override;
  // Rows [b, e) took one step (called by env.step; shards own disjoint rows).
  void count_steps(int b, int e) {
    for (int r = b; r < e; ++r) ++row_steps_[static_cast<size_t>(r)];
  }

 private:
  int64_t env_steps() const;
  std::unique_ptr<env::SimpleSpread> env_;
  EnvShape shape_;
  std::vector<int64_t> row_steps_;  // steps per env row since the start (or the loaded total)
};

}  // namespace mf
