#include "operators/curriculum/shaping.h"

namespace mf::curriculum {

double shaping_bonus(const double* nearest, int n_landmarks, double tau,
                     const ShapingParams& params) {
  double proximity = 0.0;
  double covered = 0.0;
  for (int l = 0; l < n_landmarks; ++l) {
    const double d = nearest[l];
    const double p = 1.0 - d / tau;
    if (p > 0.0) proximity += p;
    if (d < tau) covered += 1.0;
  }
  const double inv_n = 1.0 / static_cast<double>(n_landmarks);
  return params.proximity_weight * (proximity * inv_n) + params.coverage_weight * (covered * inv_n);
}

void shape_rewards_rows(int n_agents, int64_t begin, int64_t end, const double* nearest,
                        const double* raw, double tau, const ShapingParams& params, double* shaped,
                        double* bonus_out) {
  const int64_t n = n_agents;
  for (int64_t e = begin; e < end; ++e) {
    const double bonus = shaping_bonus(nearest + e * n, n_agents, tau, params);
    if (bonus_out != nullptr) bonus_out[e] = bonus;
    for (int64_t i = 0; i < n; ++i) shaped[e * n + i] = raw[e * n + i] + bonus;
  }
}

}  // namespace mf::curriculum
