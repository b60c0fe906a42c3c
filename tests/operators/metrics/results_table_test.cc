#include "operators/metrics/results_table.h"

#include <gtest/gtest.h>

namespace mf::metrics {
namespace {

EpisodeMetrics episode(double ret, double covered) {
  EpisodeMetrics e;
  e.raw_return = ret;
  e.landmarks_covered = covered;
  return e;
}

TEST(ResultsTable, FormatsMeanStdSeedsAndConfidenceInterval) {
  AlgorithmResult a;
  a.name = "oracle";
  a.seeds = {{episode(-10, 1.0), episode(-12, 0.0)}, {episode(-8, 1.0), episode(-6, 1.0)}};
  AlgorithmResult b;
  b.name = "random";
  b.seeds = {{episode(-95, 0.0)}};
  TableOptions opt;
  opt.metrics = {Metric::kRawReturn, Metric::kLandmarksCovered};
  opt.precision = 2;
  // oracle raw_return: pooled {-10,-12,-8,-6}: mean -9, sd sqrt(20/3) = 2.58; seed means -11, -7
  // (sd 2.828): CI -9 ± 12.706 * 2.828 / sqrt(2) = -9 ± 25.41.
  EXPECT_EQ(format_results_table({a, b}, opt),
            "| algorithm | metric | mean ± std | episodes | seeds | mean of seed means | 95% CI of "
            "seed means |\n"
            "|---|---|---|---|---|---|---|\n"
            "| oracle | raw_return | -9.00 ± 2.58 | 4 | 2 | -9.00 | [-34.41, 16.41] |\n"
            "| oracle | landmarks_covered | 0.75 ± 0.50 | 4 | 2 | 0.75 | [-2.43, 3.93] |\n"
            "| random | raw_return | -95.00 ± — | 1 | 1 | -95.00 | — |\n"
            "| random | landmarks_covered | 0.00 ± — | 1 | 1 | 0.00 | — |\n");
}

TEST(MetricMatrix, HasOneColumnPerAlgorithm) {
  AlgorithmResult a;
  a.name = "oracle";
  a.seeds = {{episode(-1, 1.0), episode(-3, 1.0)}};
  AlgorithmResult b;
  b.name = "random";
  b.seeds = {{episode(-20, 0.0), episode(-30, 0.0)}};
  TableOptions opt;
  opt.metrics = {Metric::kRawReturn, Metric::kLandmarksCovered};
  opt.precision = 1;
  EXPECT_EQ(format_metric_matrix({a, b}, opt),
            "| metric | oracle (n = 2) | random (n = 2) |\n"
            "|---|---|---|\n"
            "| raw_return | -2.0 ± 1.4 | -25.0 ± 7.1 |\n"
            "| landmarks_covered | 1.0 ± 0.0 | 0.0 ± 0.0 |\n");
}

}  // namespace
}  // namespace mf::metrics
