// Per-episode metrics of ../shared/spec/metrics.md, accumulated step by step over E envs.
#pragma once

#include <cstdint>
#include <string_view>
#include <vector>

namespace mf::metrics {

struct EpisodeMetrics {
  double raw_return = 0.0;              // sum over steps of mean over agents of r_i at lambda = 0.5
  double team_return = 0.0;             // sum over steps of sum over agents of r_i at lambda = 0.5
  double shaped_return = 0.0;           // sum over steps of mean over agents of s_i (0 if not fed)
  double min_landmark_distance = 0.0;   // mean over landmarks of D_l at the last step
  double mean_landmark_distance = 0.0;  // the same, averaged over all steps
  double landmarks_covered = 0.0;       // fraction of landmarks with D_l < 0.1, last step
  double landmarks_covered_tau = 0.0;   // fraction with D_l < 0.15, last step
  double collision_rate = 0.0;  // colliding pairs / (N(N-1)/2) per step, averaged (0 if N = 1)
  double collisions = 0.0;      // colliding pair-steps in the episode (an integer count)
  int64_t steps = 0;            // env steps accumulated
};

// Every metric, in the order of the spec, for tables and CSV columns.
enum class Metric {
  kRawReturn,
  kTeamReturn,
  kShapedReturn,
  kMinLandmarkDistance,
  kMeanLandmarkDistance,
  kLandmarksCovered,
  kLandmarksCoveredTau,
  kCollisionRate,
  kCollisions,
};
inline constexpr int kMetricCount = 9;
const std::vector<Metric>& all_metrics();
std::string_view metric_name(Metric m);  // "raw_return", ...
double metric_value(const EpisodeMetrics& e, Metric m);
// The field of metric m (e.*metric_member(m)), to read or fill an EpisodeMetrics by metric.
double EpisodeMetrics::*metric_member(Metric m);
// Values of one metric over a list of episodes.
std::vector<double> metric_values(const std::vector<EpisodeMetrics>& episodes, Metric m);

// The env's per-step outputs (post-step), all env-major over the full batch:
// index e for [E] arrays and e*N + i (agent i, or landmark l) for [E*N] arrays.
struct StepOutputs {
  const double* global = nullptr;            // [E]   G = -sum_l D_l
  const double* local = nullptr;             // [E*N] C_i (<= 0, minus the number of overlaps)
  const int32_t* colliding_pairs = nullptr;  // [E]   agent pairs closer than 0.3
  const double* nearest = nullptr;           // [E*N] D_l
  const double* shaped = nullptr;            // [E*N] s_i, optional
};

struct AccumulatorOptions {
  double report_local_ratio = 0.5;   // lambda of raw_return / team_return (PettingZoo default)
  double covered_radius = 0.1;       // landmarks_covered
  double covered_radius_tau = 0.15;  // landmarks_covered_tau
};

// Accumulates every metric per env. All storage is sized at construction; reset_rows,
// add_step_rows and results_rows never allocate and touch only rows [begin, end), so disjoint row
// ranges may be fed concurrently.
class EpisodeAccumulator {
 public:
  EpisodeAccumulator(int envs, int agents, const AccumulatorOptions& options = {});

  int envs() const { return envs_; }
  int agents() const { return agents_; }

  // Clears rows [begin, end) (call at every episode start).
  void reset_rows(int begin, int end);
  void reset() { reset_rows(0, envs_); }
  // Adds one env step of rows [begin, end).
  void add_step_rows(int begin, int end, const StepOutputs& out);
  void add_step(const StepOutputs& out) { add_step_rows(0, envs_, out); }

  EpisodeMetrics result(int env) const;
  void results_rows(int begin, int end, EpisodeMetrics* out) const;  // out[e] for e in rows

 private:
  struct Sums {
    double raw = 0.0;
    double team = 0.0;
    double shaped = 0.0;
    double distance = 0.0;
    double collision_rate = 0.0;
    double collisions = 0.0;
    double last_distance = 0.0;
    double last_covered = 0.0;
    double last_covered_tau = 0.0;
    int64_t steps = 0;
  };
  int envs_;
  int agents_;
  AccumulatorOptions options_;
  std::vector<Sums> sums_;
};

}  // namespace mf::metrics
