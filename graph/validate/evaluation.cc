// The "evaluation" section (docs/schema.md): validation of its keys into EvaluationSpec, part of
// the pipeline format. Deriving the evaluation pipeline and validating it belong to the training
// tools: load_evaluation_pipeline and check_evaluation in tools/train/evaluation_pipeline.h.
#include <algorithm>

#include "graph/json_util.h"
#include "graph/validate/context.h"

namespace mf::validate {

// The "evaluation" section's own keys (names of carried and log resources included).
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

}  // namespace mf::validate
