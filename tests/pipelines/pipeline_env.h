// One registry for a test binary: the built-in operators plus a plugin loader looking in the
// build tree's plugin directory; helpers to load and run shipped pipelines.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "graph/pipeline.h"
#include "graph/plugin_loader.h"
#include "graph/registry.h"
#include "graph/report.h"
#include "graph/runtime.h"

namespace mf::test {

struct PipelineEnv {
  Registry registry;
  PluginLoader loader{registry};
  PipelineEnv();
  static PipelineEnv& get();
};

// The options marlflow loads with: plugins through the env's loader, and the training tools'
// check of the derived evaluation pipeline (train::check_evaluation).
LoadOptions shipped_options();
// Loads pipelines/<file> with `sets` ("path=value") applied; the error text lists diagnostics.
LoadResult load_shipped(const std::string& file, const std::vector<std::string>& sets = {});
std::string diagnostics_text(const LoadResult& r);

// The metrics.episode_log resource named `name` of a runtime, or nullptr.
const EpisodeReporter* reporter(const Runtime& rt, const std::string& name = "log");
// Mean of column `column` over the last `rows` rows.
double tail_mean(const EpisodeReporter& log, const std::string& column, int64_t rows);

}  // namespace mf::test
