// Generalised advantage estimation GAE(lambda) and discounted returns over a [T, R] block of rows
// (row index e*N + i within a step), with correct episode-end handling:
//  - terminated[t] (true end, e.g. a goal): the value after step t is 0;
//  - truncated[t] (time limit such as max_cycles): bootstrap from truncation_values[t], the value
//    of the post-step observation (the env was reset, so values[t+1] belongs to the next episode);
//  - end of the buffer without an episode end: bootstrap from last_values (V of the observation
//    after step T-1).
// Termination wins when both flags are set. In every case the lambda-trace is cut at an episode
// end: advantages never flow across episodes.
#pragma once

#include <cstdint>

namespace mf::rl {

struct GaeInput {
  int steps = 0;          // T
  int rows = 0;           // R rows per step (E*N agent rows, or E env rows)
  int rows_per_flag = 1;  // consecutive rows sharing one flag: N for per-env flags, 1 per row
  const float* rewards = nullptr;            // [T*R]
  const float* values = nullptr;             // [T*R] V(s_t)
  const float* truncation_values = nullptr;  // [T*R] V(s'_t), read only where truncated[t]
  const float* last_values = nullptr;        // [R]   V(s_T), read only if step T-1 did not end
  const uint8_t* terminated = nullptr;       // [T*R/rows_per_flag], nonzero = terminated
  const uint8_t* truncated = nullptr;        // [T*R/rows_per_flag], nonzero = truncated
};

// advantages[t,r] = delta + gamma*lambda*(1-done)*advantages[t+1,r]; returns = advantages + values.
// Either output may be nullptr (returns needs advantages). Float arithmetic, no allocation.
void compute_gae(const GaeInput& in, float gamma, float lambda, float* advantages, float* returns);

// returns[t,r] = rewards + gamma * (0 | truncation value | last value | returns[t+1,r]):
// Monte Carlo returns bootstrapped at truncations and at the buffer end (= GAE with lambda=1).
void compute_discounted_returns(const GaeInput& in, float gamma, float* returns);

}  // namespace mf::rl
