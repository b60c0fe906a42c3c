#include "tools/train/evaluation_pipeline.h"

#include <algorithm>
#include <string>
#include <utility>
#include <vector>

#include "graph/json_util.h"

namespace mf::train {

namespace {

using nlohmann::json;

struct DerivedEvaluation {
  json j;
  EvaluationLayout layout;
  std::vector<std::pair<std::string, std::string>> set_pointers;  // resolved -> /evaluation/...
  std::string envs_pointer;                                       // resolved pointer of "envs"
};

Diagnostic evaluation_diagnostic(const std::string& file, std::string pointer, std::string message,
                                 std::string expected = "", std::string found = "") {
  return Diagnostic::at(file, std::move(pointer), std::move(message), std::move(expected),
                        std::move(found));
}

// The evaluation JSON of a canonical pipeline (see load_evaluation_pipeline); problems with the
// section go to `diags` with pointers into /evaluation. False when there were any.
bool derive_evaluation(const json& canonical, const EvaluationSpec& ev, int64_t episodes,
                       uint64_t seed, const std::string& file, DerivedEvaluation* out,
                       Diagnostics& diags) {
  const size_t before = diags.size();
  json j = canonical;
  j.erase("evaluation");
  for (const auto& [path, value] : ev.sets) {
    std::string resolved;
    std::string m = apply_path(j, path, value, &resolved);
    if (!m.empty()) {
      diags.push_back(
          evaluation_diagnostic(file, pointer_join("/evaluation/set", path),
                                "cannot apply evaluation override '" + path + "': " + m));
      continue;
    }
    out->set_pointers.emplace_back(resolved, pointer_join("/evaluation/set", path));
  }
  EvaluationLayout& lay = out->layout;
  lay.episodes = episodes;
  lay.seed = seed;
  lay.schedule_episodes = episodes;
  if (!ev.envs.empty()) {
    const json* v = find_path(j, ev.envs);
    if (v == nullptr || !v->is_number_integer() || v->get<int64_t>() < 1) {
      diags.push_back(evaluation_diagnostic(
          file, "/evaluation/envs", "'envs' does not name the env count of the pipeline",
          "a dotted path to an int >= 1, e.g. resources.env.params.envs",
          v == nullptr ? "no value at '" + ev.envs + "'" : v->dump()));
    } else {
      lay.envs = std::min(episodes, ev.max_envs);
      lay.schedule_episodes = (episodes + lay.envs - 1) / lay.envs;
      (void)apply_path(j, ev.envs, lay.envs, &out->envs_pointer);
    }
  }
  json sched = j.contains("schedule") && j["schedule"].is_object() ? j["schedule"] : json::object();
  if (!ev.schedule.is_null()) sched["episode"] = ev.schedule.at("episode");
  sched["episodes"] = lay.schedule_episodes;
  sched["every"] = json::array();
  j["schedule"] = sched;
  j["seed"] = seed;
  if (j.contains("pipeline") && j["pipeline"].is_string())
    j["pipeline"] = j["pipeline"].get<std::string>() + "-evaluation";
  out->j = std::move(j);
  return diags.size() == before;
}

bool pointer_within(const std::string& ptr, const std::string& base) {
  return ptr == base || (ptr.size() > base.size() && ptr.compare(0, base.size(), base) == 0 &&
                         ptr[base.size()] == '/');
}

// Re-addresses a diagnostic of the evaluation pipeline to the part of /evaluation behind it.
Diagnostic map_evaluation_diagnostic(const Diagnostic& in, const EvaluationSpec& ev,
                                     const DerivedEvaluation& d) {
  Diagnostic out = in;
  out.message = "evaluation pipeline: " + in.message +
                (in.pointer.empty() ? "" : " (at " + in.pointer + " of the evaluation pipeline)");
  out.pointer = "/evaluation";
  for (const auto& [resolved, section] : d.set_pointers) {
    if (pointer_within(in.pointer, resolved)) {
      out.pointer = section;
      return out;
    }
  }
  if (!d.envs_pointer.empty() && pointer_within(in.pointer, d.envs_pointer)) {
    out.pointer = "/evaluation/envs";
  } else if (!ev.schedule.is_null() && pointer_within(in.pointer, "/schedule/episode")) {
    out.pointer = "/evaluation" + in.pointer;
  }
  return out;
}

}  // namespace

void check_evaluation(const Pipeline& p, Registry& registry, const LoadOptions& options,
                      Diagnostics& out) {
  const EvaluationSpec& ev = p.evaluation;
  if (!ev.present) return;
  DerivedEvaluation d;
  if (!derive_evaluation(p.canonical, ev, ev.episodes, p.seed, p.file, &d, out)) return;
  LoadOptions nested;
  nested.load_plugin = options.load_plugin;
  LoadResult r = load_pipeline_json(d.j, registry, nested, p.file, p.dir);
  for (const auto& diag : r.diagnostics) out.push_back(map_evaluation_diagnostic(diag, ev, d));
  if (!r.ok()) return;
  const Pipeline& q = *r.pipeline;
  // The evaluation runtime is built beside the trained one (the final evaluation, `marlflow
  // eval`): both must fit. The trained pipeline alone was checked by the memory pass.
  if (options.max_memory) {
    const MemoryEstimate trained = estimate_memory(p),
                         evaluation = estimate_memory(q, MemoryUse::kEvaluate);
    const int64_t both = saturating_sum(trained.total, evaluation.total);
    if (trained.total <= *options.max_memory && both > *options.max_memory)
      out.push_back(evaluation_diagnostic(
          p.file, "/evaluation",
          "the evaluation runtime needs an estimated " + bytes_text(evaluation.total) +
              " beside the " + bytes_text(trained.total) + " of the trained pipeline, " +
              bytes_text(both) + " in all, more than the memory limit of " +
              bytes_text(*options.max_memory) +
              " (--max-memory; default: the machine's available memory); lower "
              "evaluation.max_envs (its envs run at once) or the sizes it shares; the largest: " +
              evaluation.largest(3),
          "at most " + bytes_text(*options.max_memory), bytes_text(both)));
  }
  for (size_t i = 0; i < ev.carry.size(); ++i) {
    const std::string& name = ev.carry[i];
    const ResourceSpec& a = p.resources[static_cast<size_t>(p.resource_index(name))];
    const int qi = q.resource_index(name);
    if (qi < 0 || q.resources[static_cast<size_t>(qi)].type != a.type)
      out.push_back(evaluation_diagnostic(
          p.file, pointer_join("/evaluation/carry", i),
          "carried resource '" + name + "' has another type in the evaluation pipeline", a.type,
          qi < 0 ? "nothing" : q.resources[static_cast<size_t>(qi)].type));
  }
}

LoadResult load_evaluation_pipeline(const Pipeline& trained, Registry& registry, int64_t episodes,
                                    uint64_t seed, const LoadOptions& options,
                                    EvaluationLayout* layout) {
  LoadResult res;
  const EvaluationSpec& ev = trained.evaluation;
  if (!ev.present) {
    res.diagnostics.push_back(evaluation_diagnostic(
        trained.file, "", "pipeline '" + trained.name + "' has no \"evaluation\" section",
        "an \"evaluation\" object (docs/schema.md)", "nothing"));
    return res;
  }
  DerivedEvaluation d;
  if (!derive_evaluation(trained.canonical, ev, episodes > 0 ? episodes : ev.episodes,
                         seed & static_cast<uint64_t>(INT64_MAX), trained.file, &d,
                         res.diagnostics))
    return res;
  LoadOptions opt;
  opt.threads = options.threads;
  opt.sets = options.sets;
  opt.load_plugin = options.load_plugin;
  res = load_pipeline_json(d.j, registry, opt, trained.file, trained.dir);
  if (layout != nullptr) *layout = d.layout;
  return res;
}

}  // namespace mf::train
