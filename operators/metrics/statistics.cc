#include "operators/metrics/statistics.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "base/counter_rng.h"
#include "base/portable_math.h"

namespace mf::metrics {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Continued fraction of the regularised incomplete beta function (modified Lentz's method),
// valid for x < (a + 1) / (a + b + 2).
double beta_fraction(double a, double b, double x) {
  constexpr double kTiny = 1e-300;
  constexpr double kEps = 1e-16;
  double c = 1.0;
  double d = 1.0 - (a + b) * x / (a + 1.0);
  if (std::fabs(d) < kTiny) d = kTiny;
  d = 1.0 / d;
  double f = d;
  for (int m = 1; m <= 1000; ++m) {
    const double dm = static_cast<double>(m);
    // Even step: d_{2m} = m (b - m) x / ((a + 2m - 1)(a + 2m)).
    double num = dm * (b - dm) * x / ((a + 2.0 * dm - 1.0) * (a + 2.0 * dm));
    d = 1.0 + num * d;
    if (std::fabs(d) < kTiny) d = kTiny;
    c = 1.0 + num / c;
    if (std::fabs(c) < kTiny) c = kTiny;
    d = 1.0 / d;
    f *= d * c;
    // Odd step: d_{2m+1} = -(a + m)(a + b + m) x / ((a + 2m)(a + 2m + 1)).
    num = -(a + dm) * (a + b + dm) * x / ((a + 2.0 * dm) * (a + 2.0 * dm + 1.0));
    d = 1.0 + num * d;
    if (std::fabs(d) < kTiny) d = kTiny;
    c = 1.0 + num / c;
    if (std::fabs(c) < kTiny) c = kTiny;
    d = 1.0 / d;
    const double delta = d * c;
    f *= delta;
    if (std::fabs(delta - 1.0) < kEps) break;
  }
  return f;
}

// I_x(a, b).
double incomplete_beta(double a, double b, double x) {
  if (x <= 0.0) return 0.0;
  if (x >= 1.0) return 1.0;
  const double log_front = std::lgamma(a + b) - std::lgamma(a) - std::lgamma(b) +
                           a * pmath::log(x) + b * pmath::log1p(-x);
  const double front = pmath::exp(log_front);
  if (x < (a + 1.0) / (a + b + 2.0)) return front * beta_fraction(a, b, x) / a;
  return 1.0 - front * beta_fraction(b, a, 1.0 - x) / b;
}

}  // namespace

Summary summarize(const double* values, size_t n) {
  Summary s;
  s.n = static_cast<int64_t>(n);
  if (n == 0) {
    s.mean = kNaN;
    s.std = kNaN;
    return s;
  }
  double sum = 0.0;
  for (size_t i = 0; i < n; ++i) sum += values[i];
  s.mean = sum / static_cast<double>(n);
  if (n < 2) {
    s.std = kNaN;
    return s;
  }
  double sq = 0.0;  // two-pass for accuracy
  for (size_t i = 0; i < n; ++i) {
    const double d = values[i] - s.mean;
    sq += d * d;
  }
  s.std = std::sqrt(sq / static_cast<double>(n - 1));
  return s;
}

double student_t_cdf(double t, double dof) {
  if (!(dof > 0.0) || std::isnan(t)) return kNaN;
  if (std::isinf(t)) return t > 0 ? 1.0 : 0.0;
  const double x = dof / (dof + t * t);
  const double tail = 0.5 * incomplete_beta(0.5 * dof, 0.5, x);  // P(T > |t|)
  return t > 0.0 ? 1.0 - tail : tail;
}

double student_t_quantile(double p, double dof) {
  if (!(dof >= 1.0) || !(p > 0.0 && p < 1.0)) return kNaN;
  if (p == 0.5) return 0.0;
  if (p < 0.5) return -student_t_quantile(1.0 - p, dof);
  // Bracket, then bisect on the upper tail 1 - p (computed without cancellation).
  const double tail = 1.0 - p;
  auto upper_tail = [dof](double t) {
    return 0.5 * incomplete_beta(0.5 * dof, 0.5, dof / (dof + t * t));
  };
  double lo = 0.0;
  double hi = 1.0;
  while (upper_tail(hi) > tail && hi < 1e300) {
    lo = hi;
    hi *= 2.0;
  }
  for (int it = 0; it < 200 && hi - lo > 1e-13 * hi; ++it) {
    const double mid = 0.5 * (lo + hi);
    if (upper_tail(mid) > tail) {
      lo = mid;
    } else {
      hi = mid;
    }
  }
  return 0.5 * (lo + hi);
}

SeedSummary summarize_seeds(const std::vector<std::vector<double>>& per_seed, double confidence) {
  SeedSummary out;
  std::vector<double> pooled;
  for (const std::vector<double>& v : per_seed) {
    pooled.insert(pooled.end(), v.begin(), v.end());
    out.seed_means.push_back(summarize(v).mean);
  }
  out.episodes = summarize(pooled);
  out.seeds = summarize(out.seed_means);
  const size_t s = out.seed_means.size();
  if (s < 2) {
    out.ci_low = out.ci_high = out.ci_half_width = kNaN;
    return out;
  }
  const double t = student_t_quantile(0.5 + 0.5 * confidence, static_cast<double>(s - 1));
  out.ci_half_width = t * out.seeds.std / std::sqrt(static_cast<double>(s));
  out.ci_low = out.seeds.mean - out.ci_half_width;
  out.ci_high = out.seeds.mean + out.ci_half_width;
  return out;
}

double interquartile_mean(std::vector<double> values) {
  if (values.empty()) return kNaN;
  std::sort(values.begin(), values.end());
  const size_t cut = values.size() / 4;
  double sum = 0.0;
  for (size_t i = cut; i < values.size() - cut; ++i) sum += values[i];
  return sum / static_cast<double>(values.size() - 2 * cut);
}

double quantile_sorted(const std::vector<double>& sorted, double q) {
  if (sorted.empty()) return kNaN;
  const double pos = q * static_cast<double>(sorted.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(pos));
  const size_t hi = std::min(lo + 1, sorted.size() - 1);
  return sorted[lo] + (pos - static_cast<double>(lo)) * (sorted[hi] - sorted[lo]);
}

Interval iqm_bootstrap_ci(const std::vector<std::vector<double>>& per_seed, int samples,
                          uint64_t seed, double confidence) {
  size_t total = 0;
  for (const auto& s : per_seed) total += s.size();
  if (total == 0 || samples < 1) return {kNaN, kNaN};
  const rng::StreamKey key =
      rng::StreamKey::make(seed, rng::stream_id("metrics.iqm_bootstrap"), 0, 0);
  const uint32_t seeds = static_cast<uint32_t>(per_seed.size());
  std::vector<double> replicates(static_cast<size_t>(samples));
  std::vector<double> pooled;
  for (int r = 0; r < samples; ++r) {
    pooled.clear();
    const uint64_t rep = static_cast<uint64_t>(r);
    for (uint32_t j = 0; j < seeds; ++j) {
      // Agent slot 0 draws the seeds, slot j + 1 the episodes of the j-th drawn seed.
      const std::vector<double>& drawn = per_seed[key.below(seeds, rep, 0, j)];
      const uint32_t n = static_cast<uint32_t>(drawn.size());
      for (uint32_t i = 0; i < n; ++i) pooled.push_back(drawn[key.below(n, rep, j + 1, i)]);
    }
    replicates[static_cast<size_t>(r)] = interquartile_mean(pooled);
  }
  std::sort(replicates.begin(), replicates.end());
  const double alpha = (1.0 - confidence) / 2.0;
  return {quantile_sorted(replicates, alpha), quantile_sorted(replicates, 1.0 - alpha)};
}

}  // namespace mf::metrics
