#include "tests/pipelines/pipeline_env.h"

#include <algorithm>
#include <stdexcept>

#include "graph/core/core_ops.h"
#include "graph/diagnostic.h"
#include "operators/curriculum/curriculum_ops.h"
#include "operators/env/env_ops.h"
#include "operators/metrics/metrics_ops.h"
#include "operators/policy/policy_ops.h"
#include "tools/train/evaluation_pipeline.h"

namespace mf::test {

PipelineEnv::PipelineEnv() {
  for (Status s : {register_core_operators(registry), register_env_operators(registry),
                   register_curriculum_operators(registry), register_metrics_operators(registry),
                   register_policy_operators(registry)})
    if (!s.ok()) throw std::runtime_error(s.message());
  loader.set_search_path({MF_ALGO_PLUGIN_DIR});
}

PipelineEnv& PipelineEnv::get() {
  static PipelineEnv env;
  return env;
}

LoadOptions shipped_options() {
  LoadOptions options;
  options.load_plugin = PipelineEnv::get().loader.pipeline_hook();
  options.passes = {train::check_evaluation};
  return options;
}

LoadResult load_shipped(const std::string& file, const std::vector<std::string>& sets) {
  PipelineEnv& env = PipelineEnv::get();
  LoadOptions options = shipped_options();
  for (const std::string& s : sets) {
    Override o;
    if (parse_override(s, &o)) options.sets.push_back(o);
  }
  return load_pipeline_file(std::string(MF_SOURCE_DIR) + "/pipelines/" + file, env.registry,
                            options);
}

std::string diagnostics_text(const LoadResult& r) {
  return format_diagnostics(r.diagnostics);
}

const EpisodeReporter* reporter(const Runtime& rt, const std::string& name) {
  return interface_cast<EpisodeReporter>(rt.resource(name));
}

double tail_mean(const EpisodeReporter& log, const std::string& column, int64_t rows) {
  int col = -1;
  for (size_t i = 0; i < log.columns().size(); ++i)
    if (log.columns()[i] == column) col = static_cast<int>(i);
  if (col < 0 || log.num_rows() == 0) return 0.0;
  const int64_t n = std::min(rows, log.num_rows());
  double s = 0.0;
  for (int64_t r = log.num_rows() - n; r < log.num_rows(); ++r) s += log.row(r)[col];
  return s / static_cast<double>(n);
}

}  // namespace mf::test
