// Finished run directories read back for tables, figures and the HTML report: what `marlflow
// train` and `eval` wrote (summary.json, run.json, manifest.json, pipeline.json, eval[-TAG].csv,
// metrics.csv, eval[-TAG]-record.json), each parse error naming the file (and row).
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "base/status.h"
#include "operators/metrics/episode_metrics.h"

namespace mf::report {

// One finished run (one seed of one label).
struct RunRecord {
  std::string dir;
  std::string label;  // the experiment's label (marlflow report: the pipeline name[@tag])
  uint64_t seed = 0;
  nlohmann::ordered_json summary;   // summary.json
  nlohmann::ordered_json run;       // run.json
  nlohmann::ordered_json manifest;  // manifest.json (null when the run has none)
  nlohmann::ordered_json pipeline;  // the pipeline the run trained (pipeline_final.json, else
                                    // pipeline.json)
  std::vector<metrics::EpisodeMetrics> eval;  // eval[-TAG].csv, one per evaluation episode
  // What was trained and evaluated, seed aside (setting_json): runs of one setting differ only
  // in their seed, and only they may be pooled as seeds of one row.
  nlohmann::ordered_json setting;
  std::string setting_hash;  // train::pipeline_hash of `setting`
};

// The setting of a run: {"pipeline": the trained pipeline without "seed", "threads" (the numbers
// do not depend on it) and "description", "swap_at": run.json's, and for a tagged evaluation
// "eval_set": eval-TAG.json's "set" list}.
nlohmann::ordered_json setting_json(const nlohmann::ordered_json& pipeline,
                                    const nlohmann::ordered_json& run,
                                    const nlohmann::ordered_json& tagged_eval);

// Reads `dir` (label = the pipeline name; the caller may relabel). `tag` selects eval-TAG.csv.
// Errors: not a run directory, no summary.json (not finished), no eval csv, a malformed file,
// an eval csv that disagrees with the evaluation it was written with (eval[-TAG].json from
// `marlflow eval`, else summary.json's "eval" from `marlflow train`): another row count (a
// file cut at a row boundary), episode numbers out of order, a non-finite cell, other means.
Result<RunRecord> read_run(const std::string& dir, const std::string& tag = "");

// metrics.csv by column: one value per single-env training episode, rows in file order
// ((schedule episode, env) order), so row r is training episode r + 1 of the run.
struct TrainingLog {
  std::vector<std::string> names;
  std::vector<std::vector<double>> columns;  // columns[c][row]
  size_t rows() const { return columns.empty() ? 0 : columns.front().size(); }
  // The column called `name`, or nullptr.
  const std::vector<double>* column(std::string_view name) const;
};
Result<TrainingLog> read_training_log(const std::string& dir);

// The replay of `dir` (eval-record.json, or eval-TAG-record.json), or null when it has none.
Result<nlohmann::ordered_json> read_replay(const std::string& dir, const std::string& tag = "");

// How crowded each evaluation episode's layout is: the smallest distance between two of its
// landmarks, for the first `episodes` episodes of `dir`'s replay (eval[-TAG]-record.json; its
// episode k is evaluation episode k, eval[-TAG].csv's row k). Two agents (size 0.15) covering
// two landmarks closer than 0.3 overlap. Errors name the file: no replay, fewer recorded
// episodes than `episodes` (record them all: marlflow eval DIR --record N [--tag TAG]), an
// episode without two landmarks.
Result<std::vector<double>> landmark_spacing(const std::string& dir, const std::string& tag,
                                             size_t episodes);

// The runs of one label (one row of the results table), seeds in increasing order.
struct LabelRuns {
  std::string label;
  std::string pipeline;    // pipeline name
  bool reference = false;  // a reference row (random / oracle policy), not an algorithm
  std::vector<RunRecord> runs;
};

}  // namespace mf::report
