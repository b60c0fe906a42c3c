#include "tools/train/evaluator.h"

#include <chrono>
#include <cmath>
#include <sstream>

#include "base/counter_rng.h"
#include "graph/json_util.h"
#include "operators/metrics/metrics_ops.h"
#include "operators/metrics/results_table.h"
#include "operators/metrics/statistics.h"
#include "tools/train/checkpoint.h"
#include "tools/train/episode_recorder.h"

namespace mf::train {

uint64_t evaluation_seed(uint64_t run_seed) {
  return rng::mix64(run_seed ^ rng::stream_id("evaluation")) >> 1;
}

Result<std::unique_ptr<Evaluator>> Evaluator::create(const Pipeline& trained, Registry& registry,
                                                     const EvalOptions& options) {
  if (options.episodes < 0) return Status::error("evaluation episodes must be >= 0");
  if (options.record < 0) return Status::error("recorded episodes must be >= 0");
  std::unique_ptr<Evaluator> ev(new Evaluator());
  LoadOptions lo;
  lo.threads = options.threads;
  lo.load_plugin = options.load_plugin;
  LoadResult r = load_evaluation_pipeline(trained, registry, options.episodes,
                                          evaluation_seed(trained.seed), lo, &ev->layout_);
  if (!r.ok())
    return Status::error("cannot build the evaluation pipeline of '" + trained.name + "':\n" +
                         format_diagnostics(r.diagnostics));
  ev->pipeline_ = r.pipeline;
  ev->carry_ = trained.evaluation.carry;
  RuntimeOptions ro;
  ro.threads = options.threads;
  auto rt = Runtime::create(ev->pipeline_, ro);
  if (!rt.ok()) return rt.status().with_prefix("evaluation runtime");
  ev->runtime_ = std::move(rt).value();
  const std::string& log = trained.evaluation.log;
  std::vector<std::string> found;
  for (const auto& rs : ev->pipeline_->resources) {
    auto* rep = interface_cast<EpisodeReporter>(ev->runtime_->resource(rs.name));
    if (rep == nullptr || (!log.empty() && rs.name != log)) continue;
    found.push_back(rs.name);
    ev->log_ = rep;
  }
  if (found.size() != 1) {
    if (!log.empty())
      return Status::error("evaluation: resource '" + log + "' is not an episode log");
    return Status::error(
        found.empty() ? "evaluation: the pipeline has no episode-log resource (metrics.episode_log)"
                      : "evaluation: several episode logs (" + join_names(found) +
                            "); name one with evaluation.log");
  }
  for (const auto& name : ev->carry_)
    if (ev->runtime_->resource(name) == nullptr)
      return Status::error("evaluation: carried resource '" + name + "' is missing");
  if (options.record > 0) {
    if (options.record > ev->layout_.episodes)
      return Status::error("recording " + std::to_string(options.record) +
                           " episodes of an evaluation of " + std::to_string(ev->layout_.episodes));
    auto rec = EpisodeRecorder::create(*ev->runtime_, options.record);  // checks the taps now
    if (!rec.ok()) return rec.status();
    ev->record_ = options.record;
  }
  ev->stop_ = options.stop;
  MF_RETURN_IF_ERROR(ev->runtime_->save_state(ev->initial_).with_prefix("evaluation snapshot"));
  return ev;
}

Result<EvalResult> Evaluator::evaluate(const Runtime& trained) {
  StateDict carried;
  for (const auto& name : carry_) {
    const Resource* res = trained.resource(name);
    if (res == nullptr)
      return Status::error("evaluation: the trained runtime has no resource '" + name + "'");
    StateDict d;
    MF_RETURN_IF_ERROR(res->save_state(d).with_prefix("evaluation: saving '" + name + "'"));
    carried.merge_prefixed("resources." + name, d);
  }
  return run(carried, "trained runtime");
}

Result<EvalResult> Evaluator::evaluate(const StateDict& trained_state) {
  return run(trained_state, "state");
}

Result<EvalResult> Evaluator::run(const StateDict& carried, const std::string& source) {
  const auto t0 = std::chrono::steady_clock::now();
  Runtime& rt = *runtime_;
  // Every evaluation starts from the same state: the runtime as built, then the carried weights.
  MF_RETURN_IF_ERROR(rt.load_state(initial_).with_prefix("evaluation: restoring"));
  log_->clear();
  for (const auto& name : carry_) {
    StateDict d = carried.sub("resources." + name);
    if (d.empty())
      return Status::error("evaluation: the " + source + " holds no state of resource '" + name +
                           "' (keys resources." + name + ".*)");
    MF_RETURN_IF_ERROR(
        rt.resource(name)->load_state(d).with_prefix("evaluation: loading '" + name + "'"));
  }
  rt.set_ticks(0);
  const int64_t want = layout_.episodes;
  std::optional<EpisodeRecorder> recorder;
  if (record_ > 0) {
    auto rec = EpisodeRecorder::create(rt, record_);
    if (!rec.ok()) return rec.status();
    recorder.emplace(std::move(rec).value());
  }
  for (int64_t ep = 0; ep < pipeline_->schedule.episodes && log_->num_rows() < want; ++ep) {
    if (stop_ && stop_())
      return Status::error("evaluation stopped before schedule episode " + std::to_string(ep) +
                           " of " + std::to_string(pipeline_->schedule.episodes));
    const int64_t before = log_->num_rows();
    Runtime::TickHook hook;
    if (recorder && ep == 0)  // the first schedule episode holds the first `record_` episodes
      hook = [&](int g, int64_t step) {
        recorder->capture(g, step);
        return Status();
      };
    MF_RETURN_IF_ERROR(
        rt.run_episode(ep, hook).with_prefix("evaluation episode " + std::to_string(ep)));
    if (log_->num_rows() == before)
      return Status::error("evaluation: schedule episode " + std::to_string(ep) +
                           " logged no finished episode (does the schedule step the env to its "
                           "episode length?)");
  }
  if (log_->num_rows() < want)
    return Status::error("evaluation: " + std::to_string(log_->num_rows()) + " episodes logged, " +
                         std::to_string(want) + " wanted");
  EvalResult res;
  res.episodes = reporter_episodes(*log_);
  res.episodes.resize(static_cast<size_t>(want));
  for (metrics::Metric m : metrics::all_metrics()) {
    const std::string name(metrics::metric_name(m));
    const metrics::Summary sum = metrics::summarize(metrics::metric_values(res.episodes, m));
    res.names.push_back(name);
    res.metrics[name] = MetricStats{sum.mean, sum.std, sum.n};
  }
  if (recorder) res.record = recorder->json();
  res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

std::string format_eval_table(const EvalResult& result, const std::string& title, int precision) {
  metrics::AlgorithmResult a;
  a.name = title;
  a.seeds.push_back(result.episodes);
  metrics::TableOptions opt;
  opt.precision = precision;
  return metrics::format_metric_matrix({a}, opt);
}

nlohmann::ordered_json eval_json(const EvalResult& result) {
  nlohmann::ordered_json m = nlohmann::ordered_json::object();
  for (const auto& name : result.names) {
    const MetricStats& s = result.metrics.at(name);
    m[name] = {{"mean", s.mean},
               {"std", std::isfinite(s.std) ? nlohmann::ordered_json(s.std) : nullptr},
               {"n", s.n}};
  }
  return {{"episodes", result.episodes.size()}, {"seconds", result.seconds}, {"metrics", m}};
}

std::string eval_csv(const EvalResult& result) {
  std::ostringstream os;
  os.precision(17);
  os << "episode";
  for (metrics::Metric m : metrics::all_metrics()) os << ',' << metrics::metric_name(m);
  os << ",env_steps\n";
  for (size_t i = 0; i < result.episodes.size(); ++i) {
    const metrics::EpisodeMetrics& e = result.episodes[i];
    os << i;
    for (metrics::Metric m : metrics::all_metrics()) os << ',' << metrics::metric_value(e, m);
    os << ',' << e.steps << '\n';
  }
  return os.str();
}

Status write_text_atomic(const std::string& path, const std::string& text) {
  return write_file_atomic(path, text);
}

}  // namespace mf::train
