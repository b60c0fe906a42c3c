#include "operators/rl/advantage_norm.h"

#include <array>
#include <cmath>
#include <cstddef>

namespace mf::rl {

AdvantageNormStats normalize_advantages(float* adv, int64_t n, float epsilon) {
  AdvantageNormStats s;
  if (n <= 0) return s;
  double sum = 0.0;
  for (int64_t i = 0; i < n; ++i) sum += adv[i];
  s.mean = sum / static_cast<double>(n);
  double sq = 0.0;
  for (int64_t i = 0; i < n; ++i) {
    const double d = adv[i] - s.mean;
    sq += d * d;
  }
  s.stddev = std::sqrt(sq / static_cast<double>(n));
  const double inv = 1.0 / (s.stddev + epsilon);
  for (int64_t i = 0; i < n; ++i) adv[i] = static_cast<float>((adv[i] - s.mean) * inv);
  return s;
}

void normalize_advantages_per_agent(float* adv, int64_t n, int agents, float epsilon,
                                    AdvantageNormStats* stats) {
  if (n <= 0 || agents <= 0 || agents > kMaxAdvantageAgents) return;
  std::array<double, kMaxAdvantageAgents> sum{};
  std::array<double, kMaxAdvantageAgents> sq{};
  const int64_t rows = n / agents;
  const size_t N = static_cast<size_t>(agents);
  for (int64_t r = 0; r < rows; ++r) {
    const float* a = adv + static_cast<size_t>(r) * N;
    for (size_t i = 0; i < N; ++i) sum[i] += a[i];
  }
  std::array<double, kMaxAdvantageAgents> mean{};
  for (size_t i = 0; i < N; ++i) mean[i] = sum[i] / static_cast<double>(rows);
  for (int64_t r = 0; r < rows; ++r) {
    const float* a = adv + static_cast<size_t>(r) * N;
    for (size_t i = 0; i < N; ++i) {
      const double d = a[i] - mean[i];
      sq[i] += d * d;
    }
  }
  std::array<double, kMaxAdvantageAgents> inv{};
  for (size_t i = 0; i < N; ++i) {
    const double sd = std::sqrt(sq[i] / static_cast<double>(rows));
    inv[i] = 1.0 / (sd + epsilon);
    if (stats != nullptr) stats[i] = {mean[i], sd};
  }
  for (int64_t r = 0; r < rows; ++r) {
    float* a = adv + static_cast<size_t>(r) * N;
    for (size_t i = 0; i < N; ++i) a[i] = static_cast<float>((a[i] - mean[i]) * inv[i]);
  }
}

}  // namespace mf::rl
