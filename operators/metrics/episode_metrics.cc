#include "operators/metrics/episode_metrics.h"

namespace mf::metrics {

const std::vector<Metric>& all_metrics() {
  static const std::vector<Metric> kAll = {
      Metric::kRawReturn,           Metric::kTeamReturn,           Metric::kShapedReturn,
      Metric::kMinLandmarkDistance, Metric::kMeanLandmarkDistance, Metric::kLandmarksCovered,
      Metric::kLandmarksCoveredTau, Metric::kCollisionRate,        Metric::kCollisions};
  return kAll;
}

std::string_view metric_name(Metric m) {
  switch (m) {
    case Metric::kRawReturn:
      return "raw_return";
    case Metric::kTeamReturn:
      return "team_return";
    case Metric::kShapedReturn:
      return "shaped_return";
    case Metric::kMinLandmarkDistance:
      return "min_landmark_distance";
    case Metric::kMeanLandmarkDistance:
      return "mean_landmark_distance";
    case Metric::kLandmarksCovered:
      return "landmarks_covered";
    case Metric::kLandmarksCoveredTau:
      return "landmarks_covered_tau";
    case Metric::kCollisionRate:
      return "collision_rate";
    case Metric::kCollisions:
      return "collisions";
  }
  return "unknown";
}

double EpisodeMetrics::*metric_member(Metric m) {
  switch (m) {
    case Metric::kRawReturn:
      return &EpisodeMetrics::raw_return;
    case Metric::kTeamReturn:
      return &EpisodeMetrics::team_return;
    case Metric::kShapedReturn:
      return &EpisodeMetrics::shaped_return;
    case Metric::kMinLandmarkDistance:
      return &EpisodeMetrics::min_landmark_distance;
    case Metric::kMeanLandmarkDistance:
      return &EpisodeMetrics::mean_landmark_distance;
    case Metric::kLandmarksCovered:
      return &EpisodeMetrics::landmarks_covered;
    case Metric::kLandmarksCoveredTau:
      return &EpisodeMetrics::landmarks_covered_tau;
    case Metric::kCollisionRate:
      return &EpisodeMetrics::collision_rate;
    case Metric::kCollisions:
      return &EpisodeMetrics::collisions;
  }
  return &EpisodeMetrics::raw_return;
}

double metric_value(const EpisodeMetrics& e, Metric m) { return e.*metric_member(m); }

std::vector<double> metric_values(const std::vector<EpisodeMetrics>& episodes, Metric m) {
  std::vector<double> out;
  out.reserve(episodes.size());
  for (const EpisodeMetrics& e : episodes) out.push_back(metric_value(e, m));
  return out;
}

EpisodeAccumulator::EpisodeAccumulator(int envs, int agents, const AccumulatorOptions& options)
    : envs_(envs), agents_(agents), options_(options), sums_(static_cast<size_t>(envs)) {}

void EpisodeAccumulator::reset_rows(int begin, int end) {
  for (int e = begin; e < end; ++e) sums_[e] = Sums{};
}

void EpisodeAccumulator::add_step_rows(int begin, int end, const StepOutputs& out) {
  const int n = agents_;
  const double inv_n = 1.0 / static_cast<double>(n);
  const double lr = options_.report_local_ratio;
  const double keep = 1.0 - lr;
  const int pairs = n * (n - 1) / 2;
  const double inv_pairs = pairs > 0 ? 1.0 / static_cast<double>(pairs) : 0.0;
  const double r1 = options_.covered_radius;
  const double r2 = options_.covered_radius_tau;
  for (int e = begin; e < end; ++e) {
    Sums& s = sums_[e];
    const int64_t row = static_cast<int64_t>(e) * n;
    const double g = out.global[e];
    double team = 0.0;
    for (int i = 0; i < n; ++i) team += g * keep + out.local[row + i] * lr;
    s.raw += team * inv_n;
    s.team += team;
    if (out.shaped != nullptr) {
      double shaped = 0.0;
      for (int i = 0; i < n; ++i) shaped += out.shaped[row + i];
      s.shaped += shaped * inv_n;
    }
    double dist = 0.0;
    int covered = 0;
    int covered_tau = 0;
    for (int l = 0; l < n; ++l) {
      const double d = out.nearest[row + l];
      dist += d;
      covered += d < r1 ? 1 : 0;
      covered_tau += d < r2 ? 1 : 0;
    }
    s.last_distance = dist * inv_n;
    s.distance += s.last_distance;
    s.last_covered = covered * inv_n;
    s.last_covered_tau = covered_tau * inv_n;
    const double c = static_cast<double>(out.colliding_pairs[e]);
    s.collisions += c;
    s.collision_rate += c * inv_pairs;
    ++s.steps;
  }
}

EpisodeMetrics EpisodeAccumulator::result(int env) const {
  const Sums& s = sums_[env];
  EpisodeMetrics m;
  m.raw_return = s.raw;
  m.team_return = s.team;
  m.shaped_return = s.shaped;
  m.min_landmark_distance = s.last_distance;
  m.landmarks_covered = s.last_covered;
  m.landmarks_covered_tau = s.last_covered_tau;
  m.collisions = s.collisions;
  m.steps = s.steps;
  if (s.steps > 0) {
    const double inv = 1.0 / static_cast<double>(s.steps);
    m.mean_landmark_distance = s.distance * inv;
    m.collision_rate = s.collision_rate * inv;
  }
  return m;
}

void EpisodeAccumulator::results_rows(int begin, int end, EpisodeMetrics* out) const {
  for (int e = begin; e < end; ++e) out[e] = result(e);
}

}  // namespace mf::metrics
