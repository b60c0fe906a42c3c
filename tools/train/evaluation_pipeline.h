// The evaluation pipeline of the protocol in ../shared/spec/metrics.md (greedy acting, final
// curriculum values, the env count, carried resources, the evaluation seed), derived from a
// trained pipeline's "evaluation" section. The graph parses the section as part of the pipeline
// format (EvaluationSpec, graph/pipeline.h); deriving and checking the evaluation pipeline is a
// training concern and lives here. Evaluator (evaluator.h) runs it.
#pragma once

#include <cstdint>

#include "graph/diagnostic.h"
#include "graph/pipeline.h"
#include "graph/registry.h"

namespace mf::train {

// How an evaluation pipeline splits its episodes.
struct EvaluationLayout {
  int64_t episodes = 0;           // single-env episodes reported (the first rows of the log)
  int64_t envs = 0;               // env count set through the section's "envs" (0: not set)
  int64_t schedule_episodes = 0;  // ceil(episodes / envs); `episodes` when envs is not set
  uint64_t seed = 0;              // seed of the evaluation pipeline
};

// The evaluation pipeline of `trained` (which must have an "evaluation" section): its canonical
// JSON without "evaluation", then the section's "set" overrides (as --set, node ids allowed),
// the env count min(episodes, max_envs) at "envs", the schedule (the section's "episode" list or
// the pipeline's, no "every", ceil(episodes / envs) episodes), name "<name>-evaluation" and
// `seed`; then `options.threads` and `options.sets`; validated as a full pipeline (plugins through
// options.load_plugin). episodes <= 0: the section's. options.seed is ignored (use `seed`).
LoadResult load_evaluation_pipeline(const Pipeline& trained, Registry& registry, int64_t episodes,
                                    uint64_t seed, const LoadOptions& options = {},
                                    EvaluationLayout* layout = nullptr);

// The validation pass of the evaluation section (LoadOptions::passes): derives the evaluation
// pipeline of a pipeline that has a section and validates it; each problem is reported under
// /evaluation (at the override, "envs" or schedule entry behind it, else at /evaluation with
// the evaluation pipeline's pointer in the message), and a carried resource whose type differs
// in the evaluation pipeline at /evaluation/carry/<i>. `marlflow validate` (every command that
// loads a pipeline) runs it.
void check_evaluation(const Pipeline& pipeline, Registry& registry, const LoadOptions& options,
                      Diagnostics& out);

}  // namespace mf::train
