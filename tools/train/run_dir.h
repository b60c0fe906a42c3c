// The run directory of `marlflow train` (layout in docs/cli.md):
//   pipeline.json, pipeline_final.json (after --swap-at), run.json, manifest.json, metrics.csv,
//   checkpoints/episode-<6 digits>.ckpt + checkpoints/LATEST, summary.json, eval.csv.
#pragma once

#include <cstdint>
#include <string>

#include "base/state_dict.h"
#include "base/status.h"

namespace mf::train {

// Reads a checkpoint file (checkpoint.h) and verifies its checksums.
Result<StateDict> read_checkpoint(const std::string& path);
// Path of the newest checkpoint of a run directory (named by checkpoints/LATEST).
Result<std::string> latest_checkpoint(const std::string& run_dir);
// "RUN_DIR/checkpoints/episode-000042.ckpt".
std::string checkpoint_path(const std::string& run_dir, int64_t episodes_done);

}  // namespace mf::train
