// Aggregation over episodes and seeds.
//   summarize: mean and SAMPLE standard deviation (divisor n - 1; NaN when n < 2), and n.
//   summarize_seeds: the evaluation protocol of ../shared/spec/metrics.md — mean ± std over all
//   episodes of all seeds, the per-seed means, their mean, and the 95% confidence interval of the
//   per-seed means: mean ± t(0.975, S - 1) * sd(seed means) / sqrt(S) (NaN when S < 2).
//   interquartile_mean / iqm_bootstrap_ci: the robust aggregate of Agarwal et al. (2021),
//   "Deep RL at the Edge of the Statistical Precipice", over pooled evaluation episodes.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace mf::metrics {

struct Summary {
  double mean = 0.0;
  double std = 0.0;  // sample standard deviation (n - 1); NaN when n < 2
  int64_t n = 0;
};

Summary summarize(const double* values, size_t n);
inline Summary summarize(const std::vector<double>& v) {
  return summarize(v.data(), v.size());
}

// Quantile of Student's t distribution: the t with P(T <= t) = p for `dof` degrees of freedom.
// Exact up to ~1e-10 relative (inverse of the regularised incomplete beta function by bisection).
// NaN for dof < 1 or p outside (0, 1).
double student_t_quantile(double p, double dof);
// P(T <= t) for `dof` degrees of freedom.
double student_t_cdf(double t, double dof);

struct SeedSummary {
  Summary episodes;                // over all episodes of all seeds, pooled
  std::vector<double> seed_means;  // one per seed
  Summary seeds;                   // over seed_means (seeds.mean is the mean of seed means)
  double ci_low = 0.0;             // 95% CI of the per-seed means (NaN when < 2 seeds)
  double ci_high = 0.0;
  double ci_half_width = 0.0;
};

// `per_seed[s]` holds the values of one metric over the episodes of seed s (each non-empty).
SeedSummary summarize_seeds(const std::vector<std::vector<double>>& per_seed,
                            double confidence = 0.95);

// The interquartile mean: the mean of the values left after cutting floor(n / 4) of the smallest
// and floor(n / 4) of the largest (scipy.stats.trim_mean(v, 0.25)). NaN for no values.
double interquartile_mean(std::vector<double> values);

// The q-quantile of sorted values with linear interpolation between order statistics
// (NumPy's default: position q * (n - 1)). NaN for no values.
double quantile_sorted(const std::vector<double>& sorted, double q);

struct Interval {
  double low = 0.0;
  double high = 0.0;
};

// Percentile bootstrap CI of the IQM of all episodes of all seeds, stratified by seed in two
// levels: each of `samples` replicates draws S seeds with replacement and, for each drawn seed,
// as many of its episodes as it has, with replacement; the IQM of the pooled draw is one
// replicate. So the interval carries the spread between seeds as well as within them. The draws
// come from the counter-based stream (seed, "metrics.iqm_bootstrap"): replicate r, draw j, so
// the interval is a pure function of the data and the seed. NaN bounds with no episodes.
Interval iqm_bootstrap_ci(const std::vector<std::vector<double>>& per_seed, int samples,
                          uint64_t seed, double confidence = 0.95);

}  // namespace mf::metrics
