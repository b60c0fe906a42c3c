// Running mean/std normaliser over feature columns, in the parallel-merge (Chan/Welford) form
// with a (possibly decayed) count. Used as MAPPO's ValueNorm (dim 1) and as an observation
// normaliser (dim obs_dim).
//
// Statistics: weight W, mean m[d], M2[d] = sum of weighted squared deviations, in double.
// update(batch of n rows): W' = beta*W + n, old stats weighted by beta*W, then a Chan merge.
//  - beta = 1: exact running mean/variance of everything seen (merge-order independent).
//  - beta < 1: each update call decays the past by beta. For a constant batch size this is
//    exactly MAPPO's ValueNorm (running_mean/running_mean_sq EMAs with debiasing_term,
//    per_element_update=False) in exact arithmetic, but without its E[x^2]-E[x]^2 cancellation.
// var = max(M2/W, var_floor); std = sqrt(var + epsilon). Before the first update: mean 0, var 1.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "operators/rl/rl_types.h"

namespace mf::rl {

struct RunningNormOptions {
  double beta = 1.0;       // per-update decay of past weight, in (0, 1]
  double epsilon = 1e-8;   // added to the variance under the square root
  double var_floor = 0.0;  // variance clamped below at this
  float clip = 0.0f;       // normalised outputs clipped to [-clip, clip] when clip > 0

  // MAPPO ValueNorm: beta 0.99999, var floor 1e-2, epsilon 0, no clip.
  static RunningNormOptions value_norm() { return {0.99999, 0.0, 1e-2, 0.0f}; }
  // Observation normaliser (VecNormalize-like): exact stats, epsilon 1e-8, clip 10.
  static RunningNormOptions obs_norm() { return {1.0, 1e-8, 0.0, 10.0f}; }
};

class RunningNorm {
 public:
  explicit RunningNorm(int dim, RunningNormOptions options = {});

  int dim() const { return dim_; }
  const RunningNormOptions& options() const { return options_; }

  // Folds a row-major [rows, dim] batch into the statistics (one decay step when beta < 1).
  // rows == 0 is a no-op. No allocation.
  void update(const float* x, int64_t rows);
  // Combines with statistics of disjoint data (no decay): the result equals updating with the
  // union of both data sets when beta = 1. Dimensions must match.
  void merge(const RunningNorm& other);
  void reset();

  // out = (in - mean) / std (then clipped); out may alias in.
  void normalize(const float* in, float* out, int64_t rows) const;
  // out = in * std + mean; out may alias in. (Not clipped.)
  void denormalize(const float* in, float* out, int64_t rows) const;

  double count() const { return count_; }
  double mean(int d) const { return mean_[d]; }
  double variance(int d) const;  // max(M2/W, var_floor); 1 before any update
  double stddev(int d) const;    // sqrt(variance + epsilon)

  // Keys: prefix+"count" [1], prefix+"mean" [dim], prefix+"m2" [dim].
  NamedVectors save_state(const std::string& prefix = "") const;
  // Returns false and sets *error (if given) when a key is missing or a size is wrong; the
  // statistics are unchanged then.
  bool load_state(const NamedVectors& state, const std::string& prefix = "",
                  std::string* error = nullptr);

 private:
  void refresh_cache();

  int dim_;
  RunningNormOptions options_;
  double count_ = 0.0;
  std::vector<double> mean_, m2_;
  std::vector<double> batch_mean_, batch_m2_;     // scratch for update()
  std::vector<float> shift_, scale_, inv_scale_;  // float mean, std, 1/std for the hot path
};

}  // namespace mf::rl
