// Advantage normalisation: (a - mean) / (std + epsilon) over a whole batch, or per agent.
// std is the population standard deviation (divide by n, like np.std in MAPPO); statistics are
// accumulated in double (two passes). No allocation.
#pragma once

#include <cstdint>

namespace mf::rl {

struct AdvantageNormStats {
  double mean = 0.0;
  double stddev = 0.0;
};

// Normalises adv[0..n) in place; returns the statistics used. n == 0 is a no-op.
AdvantageNormStats normalize_advantages(float* adv, int64_t n, float epsilon = 1e-8f);

// Per-agent variant: sample s belongs to agent s % agents (rows are (t, e, i) with index
// (t*E + e)*N + i). Each agent's samples are normalised by their own mean/std. `stats`, if not
// nullptr, receives `agents` entries. Requires n % agents == 0 and agents <= kMaxAgents.
inline constexpr int kMaxAdvantageAgents = 256;
void normalize_advantages_per_agent(float* adv, int64_t n, int agents, float epsilon = 1e-8f,
                                    AdvantageNormStats* stats = nullptr);

}  // namespace mf::rl
