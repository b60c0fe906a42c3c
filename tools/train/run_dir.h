// RunDirectory: the run directory of `marlflow train`, shared by `train`, `eval` and `report`
// (layout: docs/cli.md, "Run directory"):
//   pipeline.json         the canonical pipeline as the run started
//   pipeline_final.json   after --swap-at: the pipeline that runs after the swaps
//   run.json              how the run was started (format version kRunFormatVersion)
//   manifest.json         build and machine facts
//   metrics.csv           one row per single-env training episode
//   losses.csv            one row per schedule episode that runs an update graph (its metrics)
//   checkpoints/episode-NNNNNN.ckpt, checkpoints/LATEST (names the newest)
//   summary.json          written at the end of training
//   eval.csv, eval.json   the final evaluation (train) / the latest `marlflow eval`
// Only this class knows those names; commands ask it for paths and write through it (every
// write is atomic: write_file_atomic of checkpoint.h).
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "base/state_dict.h"
#include "base/status.h"

namespace mf::train {

// The text of a JSON file marlflow writes: dump(2) and a newline. JSON holds only UTF-8, but a
// Linux file name is any bytes: a string that is not UTF-8 (a pipeline path, a plugin directory,
// an --out path) is written with U+FFFD for each invalid byte instead of failing the write.
// Those fields are records for the reader; marlflow never reads a path back from them.
std::string json_file_text(const nlohmann::ordered_json& j);

// The files of a run directory (checkpoints aside).
enum class RunFile {
  kPipeline,       // pipeline.json
  kFinalPipeline,  // pipeline_final.json
  kRun,            // run.json
  kManifest,       // manifest.json
  kMetrics,        // metrics.csv
  kLosses,         // losses.csv
  kSummary,        // summary.json
  kEvalCsv,        // eval.csv
  kEvalJson,       // eval.json
};

// xxHash64 (16 hex digits) of a canonical pipeline's compact JSON text: run.json's and
// summary.json's "pipeline_hash", which resume and marlflow compare match runs by.
std::string pipeline_hash(const nlohmann::json& canonical);

class RunDirectory {
 public:
  static constexpr int kRunFormatVersion = 1;  // run.json "version"
  static constexpr int kKeepCheckpoints = 2;   // checkpoints kept by commit_checkpoint

  // The file name of `f` ("pipeline.json").
  static const char* name(RunFile f);
  // runs/<pipeline>-s<seed>-<UTC time>: where `marlflow train` puts a run without --out.
  static std::string default_path(const std::string& pipeline, uint64_t seed);

  // An existing run directory. Errors name the path and what is missing: the directory, or its
  // pipeline.json (the first file every run writes).
  static Result<RunDirectory> open(const std::string& path);
  // A new run directory at `path` (made if missing, with checkpoints/). A non-empty `path` is
  // refused, saying whether it holds a run of the pipeline with `pipeline_hash` (to resume),
  // of another pipeline or is no run at all, unless `force`: then only the layout's entries
  // are removed and nothing else in the directory is touched.
  static Result<RunDirectory> create(const std::string& path, bool force,
                                     const std::string& pipeline_hash);

  const std::string& path() const { return path_; }
  // The path of `f` in this directory.
  std::string file(RunFile f) const;
  // An evaluation file under a tag (eval-<tag>.csv / eval-<tag>.json; "" = eval.csv / eval.json):
  // an evaluation in another setting (e.g. N = 6) sits beside eval.csv, never over it.
  std::string eval_file(RunFile f, const std::string& tag) const;
  // "" when `tag` may name evaluation files (1-64 of [A-Za-z0-9_.-], not starting with '.'),
  // else what is wrong.
  static std::string check_tag(const std::string& tag);
  bool has(RunFile f) const;
  // The pipeline the run ended with: pipeline_final.json when present (a run with --swap-at),
  // else pipeline.json.
  std::string trained_pipeline_file() const;
  // run.json, parsed. Errors: missing (not a `marlflow train` run directory), not JSON, another
  // format version.
  Result<nlohmann::ordered_json> read_run() const;

  // checkpoints/episode-<6 digits>.ckpt for `episodes_done` schedule episodes.
  std::string checkpoint_path(int64_t episodes_done) const;
  // The newest checkpoint (named by checkpoints/LATEST); an error when there is none yet.
  Result<std::string> latest_checkpoint() const;
  // Every checkpoint file in checkpoints/ (episode-NNNNNN.ckpt), newest (most episodes) first;
  // empty when there is none or checkpoints/ is missing. What resume falls back along.
  std::vector<std::string> checkpoint_files() const;
  // The schedule episodes a checkpoint_path() file name records (-1 for another name).
  static int64_t checkpoint_episode(const std::string& path);
  // Makes checkpoints/ again when it is missing (e.g. removed by hand before a resume).
  Status ensure_checkpoints_dir() const;
  // Removes the temp files of atomic writes (".NAME.tmp.PID" in the run directory and in
  // checkpoints/) whose writer PID is no longer running: what a kill during a write leaves.
  // Returns the removed paths.
  std::vector<std::string> remove_orphan_temp_files() const;
  // Reads the newest checkpoint (checksums verified); `path` receives its file.
  Result<StateDict> read_latest_checkpoint(std::string* path = nullptr) const;
  // After the checkpoint file `path` (checkpoint_path) was written: LATEST names it and only
  // the kKeepCheckpoints newest checkpoints up to it stay (newer ones, which a resume fell back
  // behind, are removed).
  Status commit_checkpoint(const std::string& path) const;

  // Atomic writes of the layout's files.
  Status write(RunFile f, const std::string& bytes) const;
  Status write_json(RunFile f, const nlohmann::ordered_json& j) const;  // json_file_text(j)

 private:
  explicit RunDirectory(std::string path) : path_(std::move(path)) {}
  std::string checkpoints_dir() const;
  std::string path_;
};

}  // namespace mf::train
