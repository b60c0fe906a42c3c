// The statistics and result files of a comparison (marlflow compare / sweep / report): per label
// and metric, mean ± sample std over all evaluation episodes of all seeds, the per-seed means
// with their Student-t 95% CI, and the interquartile mean with a stratified bootstrap 95% CI
// (operators/metrics/statistics.h). Written as results.csv, results.json, results.md and the
// JSON of marl-eval.
//
// results.json:
//   {"format": "marlflow-results", "version": 1, "experiment": NAME,
//    "labels": [{"label", "pipeline", "reference": bool, "seeds": [S...], "runs": [DIR...],
//                ["grid": {KEY: VALUE...}],          (marlflow sweep: the grid point)
//                "metrics": {NAME: {"mean", "std", "n", "seeds", "seed_mean", "seed_std",
//                                   "ci95_low", "ci95_high", "iqm", "iqm_ci95_low",
//                                   "iqm_ci95_high"}}}]}
// NAME: every metric of spec/metrics.md (over evaluation episodes: n = episodes of all seeds),
// then the per-run figures env_steps, train_s and env_steps_per_s (n = seeds). Undefined values
// (a CI with one seed) are null.
#pragma once

#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "tools/report/run_results.h"

namespace mf::report {

struct StatsOptions {
  int bootstrap_samples = 2000;  // stratified bootstrap replicates of the IQM
  uint64_t bootstrap_seed = 0;   // key of the counter-based stream the resampling draws from
  double confidence = 0.95;
};

// The per-run figures beside the metrics (read from summary.json), in results order.
const std::vector<std::string>& run_figure_names();  // env_steps, train_s, env_steps_per_s

// `grids[i]` (optional, same length as `labels` when given) is label i's sweep point.
nlohmann::ordered_json results_json(const std::string& experiment,
                                    const std::vector<LabelRuns>& labels,
                                    const StatsOptions& options = {},
                                    const std::vector<nlohmann::ordered_json>& grids = {});

// One row per (label, metric): label, pipeline, reference, metric, and the fields of
// results.json's metric objects (empty cell for null).
std::string results_csv(const nlohmann::ordered_json& results);

// The Markdown table: per label the report's three columns (shaped return, min landmark
// distance, landmarks covered), raw return, landmarks covered at tau, collision rate, env steps,
// training seconds and env-steps/s as "mean ± std", then per metric the seed count, the 95% CI
// of the per-seed means and the IQM with its bootstrap CI.
std::string results_markdown(const nlohmann::ordered_json& results, int precision = 3);

// marl-eval's raw-data JSON: {"MPE": {"simple_spread_v3": {LABEL: {"run_<seed>": {"step_0":
// {"step_count", METRIC: [per evaluation episode]...}, "absolute_metrics": {METRIC: [...]}}}}}}
// (reference rows are left out: marl-eval compares algorithms).
nlohmann::ordered_json marl_eval_json(const std::vector<LabelRuns>& labels);

}  // namespace mf::report
