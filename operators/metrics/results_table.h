// Markdown tables of evaluation results (../shared/spec/metrics.md, "Evaluation protocol").
#pragma once

#include <string>
#include <vector>

#include "operators/metrics/episode_metrics.h"

namespace mf::metrics {

struct AlgorithmResult {
  std::string name;
  std::vector<std::vector<EpisodeMetrics>> seeds;  // seeds[s] = evaluation episodes of seed s
};

struct TableOptions {
  std::vector<Metric> metrics = all_metrics();
  int precision = 3;  // digits after the decimal point
};

// One row per (algorithm, metric):
// | algorithm | metric | mean ± std | episodes | seeds | mean of seed means | 95% CI of seed means
// | std is the sample standard deviation (n - 1) over all episodes of all seeds; the CI is
// Student-t over the per-seed means ("—" with fewer than two seeds).
std::string format_results_table(const std::vector<AlgorithmResult>& results,
                                 const TableOptions& options = {});

// Compact view: one row per metric, one "mean ± std" column per algorithm (all episodes of all
// seeds pooled), with the episode count in the header.
std::string format_metric_matrix(const std::vector<AlgorithmResult>& results,
                                 const TableOptions& options = {});

}  // namespace mf::metrics
