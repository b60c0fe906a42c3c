// Reward shaping of ../shared/spec/metrics.md: per-landmark proximity and coverage bonuses.
//   B_prox = w_p * (1/N) * sum_l max(0, 1 - D_l / tau)
//   B_cov  = w_c * (1/N) * sum_l [D_l < tau]
//   s_i    = r_i + B_prox + B_cov            (the same bonus for every agent of an env)
// D_l is the distance from landmark l to its nearest agent. Because the bonuses are summed per
// landmark, crowding one landmark pays less than covering distinct ones.
#pragma once

#include <cstdint>

namespace mf::curriculum {

struct ShapingParams {
  double proximity_weight = 10.0;  // w_p
  double coverage_weight = 3.0;    // w_c
};

// The shared bonus B_prox + B_cov of one env. `nearest` holds D_l for l = 0..n_landmarks-1.
// Precondition: tau > 0, n_landmarks > 0.
double shaping_bonus(const double* nearest, int n_landmarks, double tau,
                     const ShapingParams& params);

// Shapes env rows [begin, end): for every env e and agent i (index e*N + i),
// shaped[e*N + i] = raw[e*N + i] + bonus(e), with D_l of env e read from nearest[e*N + l]
// (N agents and N landmarks). `bonus_out`, if not null, receives bonus(e) at index e.
// `shaped` may alias `raw`. No allocation.
void shape_rewards_rows(int n_agents, int64_t begin, int64_t end, const double* nearest,
                        const double* raw, double tau, const ShapingParams& params, double* shaped,
                        double* bonus_out = nullptr);

}  // namespace mf::curriculum
