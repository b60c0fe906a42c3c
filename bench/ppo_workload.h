// A random rollout for the PPO update, shared by bench/ppo_update_bench.cc and
// tests/operators/ppo/ppo_update_blocks_test.cc (header only, linked into no library).
#pragma once

#include <algorithm>
#include <cstdint>

#include "base/counter_rng.h"
#include "operators/nn/modules.h"
#include "operators/ppo/actor.h"
#include "operators/rl/rollout_buffer.h"

namespace mf::bench {

// Inputs uniform in [-1, 1), actions sampled by the actor, rewards and values uniform in
// [-0.5, 0.5), no episode ends; the advantages computed and normalised as the plugins do. The
// streams are keyed by salt.
inline void fill_random_rollout(rl::RolloutBuffer& b, const ppo::PpoActor& actor, uint64_t salt) {
  const rl::RolloutConfig& c = b.config();
  const int rows = c.rows();
  const rng::StreamKey k = rng::StreamKey::make(salt, rng::stream_id("bench.random_rollout"), 0, 0);
  nn::Workspace<float> ws;
  b.clear();
  for (int t = 0; t < c.steps; ++t) {
    const auto st = static_cast<uint64_t>(t);
    for (int r = 0; r < rows * c.obs_dim; ++r)
      b.obs(t)[r] = 2.0f * k.uniform_f(st, static_cast<uint64_t>(r), 0) - 1.0f;
    for (int r = 0; r < rows * c.critic_dim; ++r)
      b.critic_input(t)[r] = 2.0f * k.uniform_f(st, static_cast<uint64_t>(r), 1) - 1.0f;
    actor.act_rows(0, rows, b.obs(t), rng::StreamKey::make(salt, 7, st, 0), false, b.actions(t),
                   b.log_probs(t), ws);
    for (int r = 0; r < rows; ++r) {
      b.rewards(t)[r] = k.uniform_f(st, static_cast<uint64_t>(r), 2) - 0.5f;
      b.values(t)[r] = k.uniform_f(st, static_cast<uint64_t>(r), 3) - 0.5f;
      b.truncation_values(t)[r] = 0.0f;
    }
    for (int e = 0; e < c.envs; ++e) {
      b.terminated(t)[e] = 0;
      b.truncated(t)[e] = 0;
    }
    b.commit_step();
  }
  std::fill(b.last_values(), b.last_values() + rows, 0.25f);
  b.compute_advantages(0.99f, 0.95f, nullptr);
  b.normalize_advantages();
}

}  // namespace mf::bench
