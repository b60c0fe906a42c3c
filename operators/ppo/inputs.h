// Network inputs built from the environment's batched observations, env rows [begin, end) only
// (so env blocks can be built concurrently). Row layout is env-major: agent row r = e*N + i.
//   actor input  [E*N, obs_dim (+ N)]:   own observation (+ one-hot agent id)
//   critic input [E*N, critic_dim]:      MAPPO: env state (= all N observations, 6N^2 floats)
//                                        + one-hot agent id; IPPO: own observation (+ one-hot)
// No allocation, no checks (callers size the outputs with actor_input_dim / critic_input_dim).
#pragma once

#include "operators/ppo/config.h"

namespace mf::ppo {

// obs: [E*N, obs_dim] full-batch base pointer; out: full-batch base pointer.
void build_actor_input_rows(const PpoConfig& config, const TaskShape& shape, int begin, int end,
                            const float* obs, float* out);
// obs as above; for MAPPO the env state is read as obs rows e*N .. e*N+N-1 concatenated, which
// is exactly SimpleSpread::state_rows (the same bytes), so no separate state array is needed.
void build_critic_input_rows(const PpoConfig& config, const TaskShape& shape, int begin, int end,
                             const float* obs, float* out);

}  // namespace mf::ppo
