// Experiments as data (experiments/*.json): which runs make a comparison — pipeline × seeds ×
// --set overrides under a label — plus reference rows (random and oracle policies). Read by
// `marlflow compare`; `marlflow sweep` builds one in memory from a grid.
//
//   {"format": "marlflow-experiment", "version": 1, "name": "report",
//    "description": "...",                     (optional)
//    "seeds": [1, 2, 3],                       (default seeds of every run; --seeds K: 1..K)
//    "record": 3,                              (optional: evaluation episodes recorded for the
//                                               replay of each label's first seed; default 3)
//    "runs": [{"label": "GACRL", "pipeline": "../pipelines/gacrl.json",
//              "set": ["resources.env.params.envs=10"],   (optional, as train --set)
//              "seeds": [1, 2]}],                          (optional: overrides "seeds")
//    "references": [{"label": "random", "pipeline": "../pipelines/random.json",
//                    "seeds": [1]}]}                       (optional; same keys as runs)
// Pipeline paths are relative to the experiment file. Labels name the result rows and the run
// directories (<out>/runs/<label>/s<seed>), so they are 1-64 of [A-Za-z0-9_.-] and distinct.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "graph/diagnostic.h"

namespace mf::report {

struct ExperimentRun {
  std::string label;
  std::string pipeline;           // path, resolved against the experiment file's folder
  std::vector<std::string> sets;  // "path=value", as `marlflow train --set`
  std::vector<uint64_t> seeds;
  bool reference = false;
  std::string pointer;          // JSON pointer of this entry ("/runs/0"), for later errors
  nlohmann::ordered_json grid;  // marlflow sweep: the grid point; else null
};

struct Experiment {
  std::string file;  // where it was read from ("" in memory)
  std::string name;
  std::string description;
  int record = 3;
  std::vector<ExperimentRun> runs;  // runs first, then references, in file order
};

// Parses and validates `j` (every problem at once, each with `file` and its JSON pointer).
// `seeds_override` > 0 replaces every entry's seeds by 1..K (references keep theirs).
Experiment parse_experiment(const nlohmann::ordered_json& j, const std::string& file,
                            int seeds_override, Diagnostics* problems);
// Reads the file (malformed JSON: a diagnostic with line and column) and parses it.
Experiment load_experiment(const std::string& file, int seeds_override, Diagnostics* problems);

}  // namespace mf::report
