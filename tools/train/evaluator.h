// The evaluation protocol of ../shared/spec/metrics.md as a reusable object: the pipeline's
// "evaluation" section (docs/schema.md) derives a separate evaluation pipeline
// (load_evaluation_pipeline, evaluation_pipeline.h) and Runtime, built once; each evaluate()
// restores that runtime's initial state, copies the state of the section's "carry" resources
// (the actor) in, and runs `episodes` single-env episodes with greedy acting, final curriculum
// values and random streams disjoint from training (the evaluation pipeline's seed is
// evaluation_seed(run seed)). Repeated evaluations of the same weights give bitwise-identical
// numbers, and evaluating never touches the trained runtime.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "base/state_dict.h"
#include "base/status.h"
#include "graph/pipeline.h"
#include "graph/registry.h"
#include "graph/report.h"
#include "graph/runtime.h"
#include "operators/metrics/episode_metrics.h"
#include "tools/train/evaluation_pipeline.h"

namespace mf::train {

struct MetricStats {
  double mean = 0, std = 0;  // std: sample std (n - 1); NaN when n < 2
  int64_t n = 0;
};

struct EvalResult {
  std::vector<std::string> names;                 // metric names, metrics.md order
  std::map<std::string, MetricStats> metrics;     // every metric of spec/metrics.md
  std::vector<metrics::EpisodeMetrics> episodes;  // every evaluation episode, (episode, env) order
  double seconds = 0;                             // wall time of the evaluation
  nlohmann::ordered_json record;                  // EpisodeRecorder::json(), or null
};

struct EvalOptions {
  int episodes = 0;  // 0: the pipeline's evaluation.episodes (metrics.md: 100)
  std::optional<int> threads;
  std::function<Status(const std::string&, Registry&)> load_plugin;  // for "plugins"
  // Record the first `record` evaluation episodes step by step (episode_recorder.h); 0 = none.
  int record = 0;
  // Asked before every evaluation schedule episode; when it returns true, evaluate() stops there
  // with an error ("evaluation stopped before schedule episode K of M") and returns nothing.
  // marlflow train passes "a SIGINT / SIGTERM is pending", so that a signal during the final
  // evaluation does not wait for all of it.
  std::function<bool()> stop;
};

// Seed of the evaluation pipeline: mix64(run_seed ^ stream_id("evaluation")) with the top bit
// cleared (pipeline seeds are < 2^63). Every counter-based stream is keyed by the seed first, so
// evaluation resets and draws never coincide with a training stream of the same run seed.
uint64_t evaluation_seed(uint64_t run_seed);

class Evaluator {
 public:
  static Result<std::unique_ptr<Evaluator>> create(const Pipeline& trained, Registry& registry,
                                                   const EvalOptions& options = {});
  // Copies the state of the section's "carry" resources (e.g. the actor) from `trained`, runs.
  Result<EvalResult> evaluate(const Runtime& trained);
  Result<EvalResult> evaluate(const StateDict& trained_state);  // "resources.<name>.*" keys

  const Pipeline& pipeline() const { return *pipeline_; }  // the evaluation pipeline
  const EvaluationLayout& layout() const { return layout_; }
  const std::vector<std::string>& carry() const { return carry_; }
  const Runtime& runtime() const { return *runtime_; }

 private:
  Evaluator() = default;
  Result<EvalResult> run(const StateDict& carried, const std::string& source);

  std::shared_ptr<const Pipeline> pipeline_;
  EvaluationLayout layout_;
  std::vector<std::string> carry_;
  std::unique_ptr<Runtime> runtime_;
  EpisodeReporter* log_ = nullptr;
  StateDict initial_;  // the evaluation runtime's state right after it was built
  int record_ = 0;
  std::function<bool()> stop_;
};

// "| metric | <title> (n = N) |" with mean ± sample std per metric (metrics.md order).
std::string format_eval_table(const EvalResult& result, const std::string& title,
                              int precision = 3);
// {"episodes": N, "seconds": s, "metrics": {name: {"mean", "std", "n"}}} (metrics.md order;
// a NaN std is written as null).
nlohmann::ordered_json eval_json(const EvalResult& result);
// One row per evaluation episode: "episode", every metric (metrics.md order), "env_steps".
std::string eval_csv(const EvalResult& result);
// Writes `text` to `path` atomically: write_file_atomic of tools/train/checkpoint.h.
Status write_text_atomic(const std::string& path, const std::string& text);

}  // namespace mf::train
