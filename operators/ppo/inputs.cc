#include "operators/ppo/inputs.h"

#include <algorithm>
#include <cstring>

namespace mf::ppo {

namespace {
void one_hot(float* out, int n, int i) {
  std::fill(out, out + n, 0.0f);
  out[i] = 1.0f;
}
}  // namespace

void build_actor_input_rows(const PpoConfig& config, const TaskShape& shape, int begin, int end,
                            const float* obs, float* out) {
  const int n = shape.agents, od = shape.obs_dim;
  const int width = actor_input_dim(config, shape);
  for (int e = begin; e < end; ++e)
    for (int i = 0; i < n; ++i) {
      const size_t r = static_cast<size_t>(e) * n + i;
      float* dst = out + r * width;
      std::memcpy(dst, obs + r * od, sizeof(float) * od);
      if (config.actor_agent_id) one_hot(dst + od, n, i);
    }
}

void build_critic_input_rows(const PpoConfig& config, const TaskShape& shape, int begin, int end,
                             const float* obs, float* out) {
  const int n = shape.agents, od = shape.obs_dim;
  const int width = critic_input_dim(config, shape);
  const bool central = config.critic == CriticKind::kCentralised;
  const bool id = central || config.critic_agent_id;
  const int base = central ? n * od : od;
  for (int e = begin; e < end; ++e)
    for (int i = 0; i < n; ++i) {
      const size_t r = static_cast<size_t>(e) * n + i;
      float* dst = out + r * width;
      const float* src = central ? obs + static_cast<size_t>(e) * n * od : obs + r * od;
      std::memcpy(dst, src, sizeof(float) * base);
      if (id) one_hot(dst + base, n, i);
    }
}

}  // namespace mf::ppo
