// Validation passes: the top level (keys, settings, the plugin list) and the schedule.
#include <filesystem>

#include "graph/json_util.h"
#include "graph/validate/context.h"

namespace mf::validate {

namespace {

int64_t int_setting(Context& cx, const json& j, const char* key, int64_t def, int64_t lo,
                    int64_t hi) {
  const json* v = get(j, key);
  if (v == nullptr) return def;
  if (!v->is_number_integer() || v->get<int64_t>() < lo || v->get<int64_t>() > hi) {
    cx.add(pointer_join("", key), std::string("bad value for '") + key + "'",
           "int in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]", found_value(*v));
    return def;
  }
  return v->get<int64_t>();
}

bool schedule_entry(Context& cx, const json& e, const std::string& ptr, Pipeline& p,
                    ScheduleEntry* out, json* canon) {
  std::vector<std::string> gnames;
  for (const auto& g : p.graphs) gnames.push_back(g.name);
  std::string gname;
  json repeat = 1;
  if (e.is_string()) {
    gname = e.get<std::string>();
  } else if (e.is_object()) {
    check_keys(cx, e, ptr, {"graph", "repeat"});
    const json* gg = get(e, "graph");
    if (gg == nullptr || !gg->is_string()) {
      cx.add(ptr, "schedule entry needs \"graph\"", "string", gg ? found_value(*gg) : "nothing");
      return false;
    }
    gname = gg->get<std::string>();
    if (const json* r = get(e, "repeat")) repeat = *r;
  } else {
    cx.add(ptr, "schedule entry must be a graph name or {\"graph\", \"repeat\"}",
           "string or object", found_value(e));
    return false;
  }
  out->graph = p.graph_index(gname);
  bool ok = true;
  if (out->graph < 0) {
    cx.add(e.is_object() ? pointer_join(ptr, "graph") : ptr,
           "schedule names unknown graph '" + gname + "'",
           "one of " + join_names(nearest_names(gname, gnames)), "'" + gname + "'");
    ok = false;
  }
  if (repeat.is_number_integer() && repeat.get<int64_t>() >= 0) {
    out->repeat = repeat.get<int64_t>();
  } else if (repeat.is_string()) {
    auto v = resolve_ref(cx.resolved_root, repeat.get<std::string>());
    if (!v || *v < 0) {
      cx.add(pointer_join(ptr, "repeat"),
             "repeat reference '" + repeat.get<std::string>() + "' does not name an integer",
             "a dotted path to an int >= 0, e.g. resources.env.params.max_cycles",
             "'" + repeat.get<std::string>() + "'");
      ok = false;
    } else {
      out->repeat = *v;
    }
  } else {
    cx.add(pointer_join(ptr, "repeat"), "bad repeat", "int >= 0 or a dotted reference",
           found_value(repeat));
    ok = false;
  }
  *canon = {{"graph", gname}, {"repeat", repeat}};
  return ok;
}

}  // namespace

void top_level(Context& cx, const json& j, Pipeline& p) {
  check_keys(cx, j, "",
             {"pipeline", "schema", "seed", "threads", "block_rows", "plugins", "resources",
              "graphs", "graph_options", "schedule", "evaluation", "description", "meta"});
  if (j.contains("meta")) cx.resolved_root["meta"] = j["meta"];
  const json* name = get(j, "pipeline");
  if (name != nullptr && !name->is_string()) {
    cx.add("/pipeline", "bad value for 'pipeline'", "string", found_value(*name));
  }
  p.name = name && name->is_string()
               ? name->get<std::string>()
               : (p.file.empty() ? "pipeline" : std::filesystem::path(p.file).stem().string());
  int64_t schema = int_setting(cx, j, "schema", kSchemaVersion, kSchemaVersion, kSchemaVersion);
  p.seed = static_cast<uint64_t>(int_setting(cx, j, "seed", 0, 0, INT64_MAX));
  p.threads = static_cast<int>(int_setting(cx, j, "threads", kDefaultThreads, 1, 256));
  p.block_rows = int_setting(cx, j, "block_rows", kDefaultBlockRows, 1, INT64_MAX);
  cx.canon["pipeline"] = p.name;
  cx.canon["schema"] = schema;
  cx.canon["seed"] = p.seed;
  cx.canon["threads"] = p.threads;
  cx.canon["block_rows"] = p.block_rows;
}

std::vector<std::pair<std::string, const json*>> plugin_list(Context& cx, const json& j,
                                                             Pipeline& p) {
  std::vector<std::pair<std::string, const json*>> entries;
  cx.canon["plugins"] = json::array();
  const json* pl = get(j, "plugins");
  if (pl == nullptr) return entries;
  if (!pl->is_array()) {
    cx.add("/plugins", "'plugins' must be an array of names", "array", found_value(*pl));
    return entries;
  }
  for (size_t i = 0; i < pl->size(); ++i) {
    const json& e = (*pl)[i];
    entries.emplace_back(pointer_join("/plugins", i), &e);
    if (!e.is_string()) continue;  // load_plugins reports it, in list order with load failures
    p.plugins.push_back(e.get<std::string>());
    cx.canon["plugins"].push_back(e.get<std::string>());
  }
  return entries;
}

void schedule(Context& cx, const json& j, Pipeline& p) {
  json cs = json::object();
  const json* s = get(j, "schedule");
  PipelineSchedule& sc = p.schedule;
  if (s == nullptr) {
    // Default: one episode running every graph once, in name order.
    cs["episodes"] = 1;
    cs["episode"] = json::array();
    for (size_t i = 0; i < p.graphs.size(); ++i) {
      sc.episode.push_back(ScheduleEntry{static_cast<int>(i), 1});
      cs["episode"].push_back({{"graph", p.graphs[i].name}, {"repeat", 1}});
    }
    cs["every"] = json::array();
    cx.canon["schedule"] = cs;
    return;
  }
  if (!s->is_object()) {
    cx.add("/schedule", "'schedule' must be an object", "object", found_value(*s));
    return;
  }
  check_keys(cx, *s, "/schedule", {"episodes", "episode", "every"});
  json ep = 1;
  if (const json* e = get(*s, "episodes")) ep = *e;
  if (ep.is_number_integer() && ep.get<int64_t>() >= 0) {
    sc.episodes = ep.get<int64_t>();
  } else if (ep.is_string() && resolve_ref(cx.resolved_root, ep.get<std::string>())) {
    sc.episodes = *resolve_ref(cx.resolved_root, ep.get<std::string>());
  } else {
    cx.add("/schedule/episodes", "bad episode count", "int >= 0 or a dotted reference",
           found_value(ep));
  }
  cs["episodes"] = ep;
  cs["episode"] = json::array();
  if (const json* list = get(*s, "episode")) {
    if (!list->is_array()) {
      cx.add("/schedule/episode", "'episode' must be an array of entries", "array",
             found_value(*list));
    } else {
      for (size_t i = 0; i < list->size(); ++i) {
        ScheduleEntry se;
        json c;
        if (schedule_entry(cx, (*list)[i], pointer_join("/schedule/episode", i), p, &se, &c))
          sc.episode.push_back(se);
        cs["episode"].push_back(c);
      }
    }
  }
  cs["every"] = json::array();
  if (const json* ev = get(*s, "every")) {
    if (!ev->is_array()) {
      cx.add("/schedule/every", "'every' must be an array of {\"episodes\": K, \"run\": [...]}",
             "array", found_value(*ev));
    } else {
      for (size_t i = 0; i < ev->size(); ++i) {
        const json& e = (*ev)[i];
        std::string ptr = pointer_join("/schedule/every", i);
        if (!e.is_object()) {
          cx.add(ptr, "bad 'every' entry", "{\"episodes\": K, \"run\": [...]}", found_value(e));
          continue;
        }
        check_keys(cx, e, ptr, {"episodes", "run"});
        EveryEntry ee;
        const json* k = get(e, "episodes");
        if (k == nullptr || !k->is_number_integer() || k->get<int64_t>() < 1) {
          cx.add(k ? pointer_join(ptr, "episodes") : ptr, "bad 'every' period", "int >= 1",
                 k ? found_value(*k) : "nothing");
        } else {
          ee.episodes = k->get<int64_t>();
        }
        json ce = {{"episodes", ee.episodes}, {"run", json::array()}};
        const json* run = get(e, "run");
        if (run == nullptr || !run->is_array()) {
          cx.add(run ? pointer_join(ptr, "run") : ptr, "'every' entry needs a 'run' array", "array",
                 run ? found_value(*run) : "nothing");
        } else {
          for (size_t r = 0; r < run->size(); ++r) {
            ScheduleEntry se;
            json c;
            if (schedule_entry(cx, (*run)[r], pointer_join(pointer_join(ptr, "run"), r), p, &se,
                               &c))
              ee.run.push_back(se);
            ce["run"].push_back(c);
          }
        }
        sc.every.push_back(std::move(ee));
        cs["every"].push_back(ce);
      }
    }
  }
  cx.canon["schedule"] = cs;
}

}  // namespace mf::validate
