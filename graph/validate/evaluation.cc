// The "evaluation" section (docs/schema.md): validation of its keys, the derivation of the
// evaluation pipeline (load_evaluation_pipeline) and the validation of that pipeline, whose
// problems are reported under /evaluation.
#include <algorithm>

#include "graph/json_util.h"
#include "graph/validate/context.h"

namespace mf {

using nlohmann::json;
using validate::apply_value;
using validate::find_path;

namespace {

struct DerivedEvaluation {
  json j;
  EvaluationLayout layout;
  std::vector<std::pair<std::string, std::string>> set_pointers;  // resolved -> /evaluation/...
  std::string envs_pointer;                                       // resolved pointer of "envs"
};

Diagnostic evaluation_diagnostic(const std::string& file, std::string pointer, std::string message,
                                 std::string expected = "", std::string found = "") {
  Diagnostic d;
  d.file = file;
  d.pointer = std::move(pointer);
  d.message = std::move(message);
  d.expected = std::move(expected);
  d.found = std::move(found);
  return d;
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
    std::string m = apply_value(j, path, value, &resolved);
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
      (void)apply_value(j, ev.envs, lay.envs, &out->envs_pointer);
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

namespace validate {

// The "evaluation" section: its own keys here; the derived evaluation pipeline is validated
// once the rest of the pipeline is clean (check_evaluation).
void evaluation(Context& cx, const json& j, Pipeline& p) {
  const json* e = get(j, "evaluation");
  if (e == nullptr) return;
  EvaluationSpec& ev = p.evaluation;
  ev.present = true;
  if (!e->is_object()) {
    cx.add("/evaluation", "'evaluation' must be an object", "object", found_value(*e));
    return;
  }
  check_keys(cx, *e, "/evaluation",
             {"episodes", "max_envs", "carry", "set", "envs", "schedule", "log", "doc"});
  auto count = [&](const char* key, int64_t def, int64_t hi) {
    const json* v = get(*e, key);
    if (v == nullptr) return def;
    if (!v->is_number_integer() || v->get<int64_t>() < 1 || v->get<int64_t>() > hi) {
      cx.add(pointer_join("/evaluation", key), std::string("bad value for '") + key + "'",
             "int in [1, " + std::to_string(hi) + "]", found_value(*v));
      return def;
    }
    return v->get<int64_t>();
  };
  ev.episodes = count("episodes", ev.episodes, 10000000);
  ev.max_envs = count("max_envs", ev.max_envs, 1000000);
  json ce = {{"episodes", ev.episodes}, {"max_envs", ev.max_envs}};
  std::vector<std::string> rnames;
  for (const auto& r : p.resources) rnames.push_back(r.name);
  auto resource_name = [&](const json& v, const std::string& ptr, const std::string& what,
                           std::string* out) {
    if (!v.is_string()) {
      cx.add(ptr, what + " must be a resource name", "string", found_value(v));
      return false;
    }
    *out = v.get<std::string>();
    if (p.resource_index(*out) < 0) {
      cx.add(ptr, what + " names unknown resource '" + *out + "'",
             rnames.empty() ? "a resource declared under /resources"
                            : "one of " + join_names(nearest_names(*out, rnames)),
             "'" + *out + "'");
      return false;
    }
    return true;
  };
  ce["carry"] = json::array();
  if (const json* carry = get(*e, "carry")) {
    if (!carry->is_array()) {
      cx.add("/evaluation/carry", "'carry' must be an array of resource names", "array",
             found_value(*carry));
    } else {
      for (size_t i = 0; i < carry->size(); ++i) {
        std::string name;
        std::string ptr = pointer_join("/evaluation/carry", i);
        if (!resource_name((*carry)[i], ptr, "'carry'", &name)) continue;
        if (std::find(ev.carry.begin(), ev.carry.end(), name) != ev.carry.end()) {
          cx.add(ptr, "resource '" + name + "' is carried twice", "each resource once",
                 "'" + name + "'");
          continue;
        }
        ev.carry.push_back(name);
        ce["carry"].push_back(name);
      }
    }
  }
  ce["set"] = json::object();
  if (const json* set = get(*e, "set")) {
    if (!set->is_object()) {
      cx.add("/evaluation/set", "'set' must map dotted paths to values", "object",
             found_value(*set));
    } else {
      for (auto it = set->begin(); it != set->end(); ++it) {
        if (it.value().is_null()) continue;  // null: a derived file drops a base's override
        ev.sets.emplace_back(it.key(), it.value());
        ce["set"][it.key()] = it.value();
      }
    }
  }
  if (const json* envs = get(*e, "envs")) {
    if (!envs->is_string() || envs->get<std::string>().empty()) {
      cx.add("/evaluation/envs", "'envs' must be the dotted path of the env count",
             "string, e.g. resources.env.params.envs", found_value(*envs));
    } else {
      ev.envs = envs->get<std::string>();
      ce["envs"] = ev.envs;
    }
  }
  if (const json* sc = get(*e, "schedule")) {
    if (!sc->is_object()) {
      cx.add("/evaluation/schedule", "'schedule' must be {\"episode\": [...]}", "object",
             found_value(*sc));
    } else {
      check_keys(cx, *sc, "/evaluation/schedule", {"episode"});
      const json* list = get(*sc, "episode");
      if (list == nullptr || !list->is_array()) {
        cx.add(list ? "/evaluation/schedule/episode" : "/evaluation/schedule",
               "the evaluation schedule needs an 'episode' array (its episode count comes "
               "from 'episodes')",
               "array", list ? found_value(*list) : "nothing");
      } else {
        ev.schedule = json{{"episode", *list}};
        ce["schedule"] = ev.schedule;
      }
    }
  }
  if (const json* log = get(*e, "log")) {
    std::string name;
    if (resource_name(*log, "/evaluation/log", "'log'", &name)) {
      ev.log = name;
      ce["log"] = name;
    }
  }
  if (const json* doc = get(*e, "doc")) ce["doc"] = *doc;
  cx.canon["evaluation"] = ce;
}

// Derives the evaluation pipeline and validates it; its problems are reported under
// /evaluation (the override, "envs" or schedule entry behind each, else /evaluation itself).
void check_evaluation(Context& cx, const Pipeline& p) {
  const EvaluationSpec& ev = p.evaluation;
  DerivedEvaluation d;
  if (!derive_evaluation(p.canonical, ev, ev.episodes, p.seed, cx.file, &d, *cx.out)) return;
  LoadOptions nested;
  nested.load_plugin = cx.options.load_plugin;
  LoadResult r = load_pipeline_json(d.j, cx.registry, nested, cx.file, p.dir);
  for (const auto& diag : r.diagnostics) cx.out->push_back(map_evaluation_diagnostic(diag, ev, d));
  if (!r.ok()) return;
  const Pipeline& q = *r.pipeline;
  for (size_t i = 0; i < ev.carry.size(); ++i) {
    const std::string& name = ev.carry[i];
    const ResourceSpec& a = p.resources[static_cast<size_t>(p.resource_index(name))];
    int qi = q.resource_index(name);
    if (qi < 0 || q.resources[static_cast<size_t>(qi)].type != a.type)
      cx.add(pointer_join("/evaluation/carry", i),
             "carried resource '" + name + "' has another type in the evaluation pipeline", a.type,
             qi < 0 ? "nothing" : q.resources[static_cast<size_t>(qi)].type);
  }
}

}  // namespace validate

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

}  // namespace mf
