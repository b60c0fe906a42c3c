// Graph wrappers of the simple_spread environment (target mf_env_ops): the env.simple_spread
// resource and the env.reset, env.observe and env.step operators. Thin: the numeric work is
// mf::env::SimpleSpread; these classes only map ports, params and row blocks onto it.
#pragma once

#include <memory>

#include "graph/registry.h"
#include "graph/resource.h"
#include "operators/env/simple_spread.h"

namespace mf {

// Registers env.simple_spread (resource), env.reset, env.observe and env.step.
Status register_env_operators(Registry& registry);

// Resource "env.simple_spread": one vectorised SimpleSpread of `envs` x `agents`.
// State dict: doubles are stored bit-exactly as pairs of i32 words ("agent_pos", "agent_vel",
// "landmark_pos": i32 [E, N, 2, 2]), plus "step_count" and "ready" (i32 [E]) and the scalar
// "local_ratio".
class SimpleSpreadResource : public Resource {
 public:
  Status open(const ResourceContext& ctx) override;
  Status save_state(StateDict& out) const override;
  Status load_state(const StateDict& in) override;

  env::SimpleSpread& env() { return *env_; }
  const env::SimpleSpread& env() const { return *env_; }
  bool is_open() const { return env_ != nullptr; }

 private:
  std::unique_ptr<env::SimpleSpread> env_;
};

}  // namespace mf
