#include "operators/rl/gae.h"

#include <cstddef>

namespace mf::rl {

void compute_gae(const GaeInput& in, float gamma, float lambda, float* advantages, float* returns) {
  const int T = in.steps;
  const int R = in.rows;
  const int k = in.rows_per_flag;
  const int groups = R / k;
  const float gl = gamma * lambda;
  // Backwards over time (outermost), rows innermost; each row's trace lives in advantages[t+1].
  for (int t = T - 1; t >= 0; --t) {
    const size_t base = static_cast<size_t>(t) * R;
    const float* rew = in.rewards + base;
    const float* val = in.values + base;
    const bool last_step = (t == T - 1);
    const float* next_val = last_step ? in.last_values : in.values + base + R;
    const float* next_adv = last_step ? nullptr : advantages + base + R;
    const float* trunc_val = in.truncation_values + base;
    float* adv = advantages + base;
    for (int g = 0; g < groups; ++g) {
      const size_t f = static_cast<size_t>(t) * groups + g;
      const bool term = in.terminated[f] != 0;
      const bool trunc = in.truncated[f] != 0;
      const int r0 = g * k;
      if (term) {
        for (int r = r0; r < r0 + k; ++r) adv[r] = rew[r] - val[r];
      } else if (trunc) {
        for (int r = r0; r < r0 + k; ++r) adv[r] = rew[r] + gamma * trunc_val[r] - val[r];
      } else if (last_step) {
        for (int r = r0; r < r0 + k; ++r) adv[r] = rew[r] + gamma * next_val[r] - val[r];
      } else {
        for (int r = r0; r < r0 + k; ++r) {
          const float delta = rew[r] + gamma * next_val[r] - val[r];
          adv[r] = delta + gl * next_adv[r];
        }
      }
    }
  }
  if (returns != nullptr) {
    const size_t n = static_cast<size_t>(T) * R;
    for (size_t i = 0; i < n; ++i) returns[i] = advantages[i] + in.values[i];
  }
}

void compute_discounted_returns(const GaeInput& in, float gamma, float* returns) {
  const int T = in.steps;
  const int R = in.rows;
  const int k = in.rows_per_flag;
  const int groups = R / k;
  for (int t = T - 1; t >= 0; --t) {
    const size_t base = static_cast<size_t>(t) * R;
    const float* rew = in.rewards + base;
    const bool last_step = (t == T - 1);
    const float* next = last_step ? in.last_values : returns + base + R;
    const float* trunc_val = in.truncation_values + base;
    float* ret = returns + base;
    for (int g = 0; g < groups; ++g) {
      const size_t f = static_cast<size_t>(t) * groups + g;
      const int r0 = g * k;
      if (in.terminated[f] != 0) {
        for (int r = r0; r < r0 + k; ++r) ret[r] = rew[r];
      } else if (in.truncated[f] != 0) {
        for (int r = r0; r < r0 + k; ++r) ret[r] = rew[r] + gamma * trunc_val[r];
      } else {
        for (int r = r0; r < r0 + k; ++r) ret[r] = rew[r] + gamma * next[r];
      }
    }
  }
}

}  // namespace mf::rl
