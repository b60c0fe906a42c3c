#include "graph/pipeline.h"

#include <algorithm>
#include <exception>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "graph/json_util.h"
#include "graph/pipeline_extends.h"
#include "graph/validate_resources.h"

namespace mf {

using nlohmann::json;
namespace fs = std::filesystem;

int GraphSpec::node_index(const std::string& id) const {
  for (size_t i = 0; i < nodes.size(); ++i)
    if (nodes[i].id == id) return static_cast<int>(i);
  return -1;
}

int Pipeline::graph_index(const std::string& n) const {
  for (size_t i = 0; i < graphs.size(); ++i)
    if (graphs[i].name == n) return static_cast<int>(i);
  return -1;
}

int Pipeline::resource_index(const std::string& n) const {
  for (size_t i = 0; i < resources.size(); ++i)
    if (resources[i].name == n) return static_cast<int>(i);
  return -1;
}

// ---------------------------------------------------------------------------------------------
// Parsing with line/column and duplicate-key detection.

namespace {

struct Frame {
  bool array = false;
  int64_t index = -1;
  std::string key;
  std::set<std::string> keys;
};

std::string frames_pointer(const std::vector<Frame>& st) {
  std::string p;
  for (const auto& f : st)
    p = f.array ? pointer_join(p, static_cast<size_t>(f.index)) : pointer_join(p, f.key);
  return p;
}

void line_col(const std::string& text, size_t byte, int* line, int* col) {
  *line = 1;
  *col = 1;
  for (size_t i = 0; i + 1 < byte && i < text.size(); ++i) {
    if (text[i] == '\n') {
      ++*line;
      *col = 1;
    } else {
      ++*col;
    }
  }
}

}  // namespace

std::optional<json> parse_json_text(const std::string& text, const std::string& file,
                                    Diagnostics& out) {
  std::vector<Frame> st;
  Diagnostics dups;
  auto cb = [&](int, json::parse_event_t ev, json& parsed) -> bool {
    using E = json::parse_event_t;
    if ((ev == E::object_start || ev == E::array_start || ev == E::value) && !st.empty() &&
        st.back().array)
      ++st.back().index;
    switch (ev) {
      case E::object_start:
        st.push_back(Frame{});
        break;
      case E::array_start:
        st.push_back(Frame{true, -1, "", {}});
        break;
      case E::object_end:
      case E::array_end:
        if (!st.empty()) st.pop_back();
        break;
      case E::key: {
        std::string k = parsed.get<std::string>();
        st.back().key = k;
        if (!st.back().keys.insert(k).second) {
          Diagnostic d;
          d.file = file;
          d.pointer = frames_pointer(st);
          bool in_inputs =
              st.size() >= 2 && !st[st.size() - 2].array && st[st.size() - 2].key == "in";
          d.message = in_inputs ? "input '" + k + "' is bound twice" : "duplicate key '" + k + "'";
          if (in_inputs) d.port = k;
          dups.push_back(std::move(d));
        }
        break;
      }
      case E::value:
        break;
    }
    return true;
  };
  try {
    json j = json::parse(text, cb);
    for (auto& d : dups) out.push_back(std::move(d));
    return j;
  } catch (const json::parse_error& e) {
    Diagnostic d;
    d.file = file;
    line_col(text, e.byte, &d.line, &d.column);
    std::string what = e.what();
    auto colon = what.find(": ");
    d.message = "malformed JSON: " + (colon == std::string::npos ? what : what.substr(colon + 2));
    out.push_back(std::move(d));
    return std::nullopt;
  }
}

// ---------------------------------------------------------------------------------------------
// Merging and overrides.

bool parse_override(const std::string& text, Override* out) {
  auto eq = text.find('=');
  if (eq == std::string::npos || eq == 0) return false;
  out->path = text.substr(0, eq);
  out->value = text.substr(eq + 1);
  return true;
}

namespace {
std::vector<std::string> split_dots(const std::string& path) {
  std::vector<std::string> parts;
  std::string cur;
  for (char c : path) {
    if (c == '.') {
      parts.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  parts.push_back(cur);
  return parts;
}

bool is_index(const std::string& s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
}

std::string dotted_to_pointer(const std::string& path) {
  std::string p;
  for (const auto& part : split_dots(path)) p = pointer_join(p, part);
  return p;
}
}  // namespace

namespace {
// Sets `value` at a dotted path; `resolved` receives the JSON pointer it landed on (ids resolved to
// indices). "" on success, else the problem.
std::string apply_value(json& j, const std::string& path, const json& value,
                        std::string* resolved) {
  json* cur = &j;
  std::string ptr;
  auto parts = split_dots(path);
  for (size_t i = 0; i < parts.size(); ++i) {
    const std::string& part = parts[i];
    if (part.empty()) return "empty path component in '" + path + "'";
    const bool last = i + 1 == parts.size();
    if (cur->is_array()) {
      size_t idx = 0;
      if (is_index(part)) {
        idx = std::stoul(part);
        if (idx >= cur->size())
          return "index " + part + " is out of range (array has " + std::to_string(cur->size()) +
                 " elements)";
      } else {
        std::vector<std::string> ids;
        bool found = false;
        for (size_t k = 0; k < cur->size(); ++k) {
          const json& e = (*cur)[k];
          if (!e.is_object()) continue;
          auto id = e.find("id");
          if (id == e.end() || !id->is_string()) continue;
          ids.push_back(id->get<std::string>());
          if (!found && ids.back() == part) {
            idx = k;
            found = true;
          }
        }
        if (!found) {
          if (ids.empty()) return "'" + part + "' is not an array index";
          return "no element with id '" + part + "' (ids: " + join_names(ids) + ")";
        }
      }
      ptr = pointer_join(ptr, idx);
      if (last)
        (*cur)[idx] = value;
      else
        cur = &(*cur)[idx];
    } else if (cur->is_object() || cur->is_null()) {
      ptr = pointer_join(ptr, part);
      if (last)
        (*cur)[part] = value;
      else
        cur = &(*cur)[part];
    } else {
      return "cannot descend into a " + std::string(cur->type_name()) + " at '" + part + "'";
    }
  }
  if (resolved != nullptr) *resolved = ptr;
  return "";
}

json override_value(const std::string& text) {
  try {
    return json::parse(text);
  } catch (const std::exception&) {
    return text;
  }
}
}  // namespace

std::string apply_override(json& j, const Override& o) {
  return apply_value(j, o.path, override_value(o.value), nullptr);
}

// ---------------------------------------------------------------------------------------------
// The evaluation pipeline (the "evaluation" section).

namespace {

// The value at a dotted path (node ids allowed in arrays of objects), or nullptr.
const json* find_path(const json& j, const std::string& path) {
  const json* cur = &j;
  for (const auto& part : split_dots(path)) {
    if (cur->is_object()) {
      auto it = cur->find(part);
      if (it == cur->end()) return nullptr;
      cur = &*it;
    } else if (cur->is_array()) {
      const json* next = nullptr;
      if (is_index(part)) {
        if (std::stoul(part) < cur->size()) next = &(*cur)[std::stoul(part)];
      } else {
        for (const auto& e : *cur) {
          if (e.is_object() && e.contains("id") && e["id"] == part) {
            next = &e;
            break;
          }
        }
      }
      if (next == nullptr) return nullptr;
      cur = next;
    } else {
      return nullptr;
    }
  }
  return cur;
}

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

// ---------------------------------------------------------------------------------------------
// Validation.

namespace {

struct Ctx {
  std::string file;
  Diagnostics* out;
  void add(std::string pointer, std::string message, std::string expected = "",
           std::string found = "", std::string node = "", std::string port = "",
           std::string param = "") {
    Diagnostic d;
    d.file = file;
    d.pointer = std::move(pointer);
    d.message = std::move(message);
    d.expected = std::move(expected);
    d.found = std::move(found);
    d.node = std::move(node);
    d.port = std::move(port);
    d.param = std::move(param);
    out->push_back(std::move(d));
  }
};

std::string kind_word(const json& v) {
  if (v.is_number_integer()) return "int";
  if (v.is_number()) return "float";
  return v.type_name();
}

std::string found_value(const json& v) {
  std::string s = v.dump();
  if (s.size() > 60) s = s.substr(0, 57) + "...";
  return kind_word(v) + " " + s;
}

void check_keys(Ctx& c, const json& obj, const std::string& ptr,
                const std::vector<std::string>& allowed, const std::string& node = "") {
  for (auto it = obj.begin(); it != obj.end(); ++it) {
    if (std::find(allowed.begin(), allowed.end(), it.key()) != allowed.end()) continue;
    c.add(pointer_join(ptr, it.key()), "unknown key '" + it.key() + "'",
          "one of " + join_names(nearest_names(it.key(), allowed, 3)), "'" + it.key() + "'", node);
  }
}

// Resolves parameters against specs: unknown, missing, wrong, out of range; fills defaults.
json resolve_params(Ctx& c, const json* given, const std::vector<ParamSpec>& specs,
                    const std::string& ptr, const std::string& node, const std::string& owner) {
  json out = json::object();
  std::vector<std::string> names;
  for (const auto& s : specs) names.push_back(s.name);
  if (given != nullptr && !given->is_object()) {
    c.add(ptr, "parameters must be an object", "object", found_value(*given), node);
    given = nullptr;
  }
  if (given != nullptr) {
    for (auto it = given->begin(); it != given->end(); ++it) {
      if (std::find(names.begin(), names.end(), it.key()) == names.end()) {
        c.add(pointer_join(ptr, it.key()), "unknown parameter '" + it.key() + "' of " + owner,
              names.empty() ? "no parameters"
                            : "one of " + join_names(nearest_names(it.key(), names, 3)),
              "'" + it.key() + "'", node, "", it.key());
      }
    }
  }
  for (const auto& s : specs) {
    const json* v = nullptr;
    if (given != nullptr) {
      auto it = given->find(s.name);
      if (it != given->end()) v = &*it;
    }
    if (v == nullptr) {
      if (s.default_value) {
        out[s.name] = *s.default_value;
      } else {
        c.add(ptr, "missing required parameter '" + s.name + "' of " + owner, describe_param(s),
              "nothing", node, "", s.name);
      }
      continue;
    }
    std::string m = check_param_value(s, *v);
    if (!m.empty()) {
      bool range = m.rfind("expected " + describe_param(s), 0) == 0 && (s.min || s.max) &&
                   (v->is_number() || v->is_array());
      c.add(pointer_join(ptr, s.name),
            std::string(range ? "value out of range" : "bad value") + " for parameter '" + s.name +
                "'",
            describe_param(s), found_value(*v), node, "", s.name);
    }
    out[s.name] = *v;
  }
  return out;
}

const json* get(const json& obj, const char* key) {
  if (!obj.is_object()) return nullptr;
  auto it = obj.find(key);
  return it == obj.end() ? nullptr : &*it;
}

// Looks up a dotted reference ("resources.env.params.max_cycles" or "env.max_cycles").
std::optional<int64_t> resolve_ref(const json& root, const std::string& ref) {
  auto walk = [&](const std::vector<std::string>& parts) -> const json* {
    const json* cur = &root;
    for (const auto& p : parts) {
      if (cur->is_object()) {
        auto it = cur->find(p);
        if (it == cur->end()) return nullptr;
        cur = &*it;
      } else if (cur->is_array() && is_index(p) && std::stoul(p) < cur->size()) {
        cur = &(*cur)[std::stoul(p)];
      } else {
        return nullptr;
      }
    }
    return cur;
  };
  auto parts = split_dots(ref);
  const json* v = walk(parts);
  if (v == nullptr && parts.size() == 2) v = walk({"resources", parts[0], "params", parts[1]});
  if (v == nullptr || !v->is_number_integer()) return std::nullopt;
  return v->get<int64_t>();
}

std::string shape_text(const std::vector<std::string>& dims) {
  return "[" + join_names(dims) + "]";
}

struct PendingEdge {
  int node;
  int port_in;
  std::string src_node;
  std::string src_port;
  bool delayed;
  std::string ptr;
};

class Validator {
 public:
  Validator(Registry& reg, const LoadOptions& opt, Ctx c) : reg_(reg), opt_(opt), c_(c) {}

  std::shared_ptr<Pipeline> run(const json& j, const std::string& file) {
    auto p = std::make_shared<Pipeline>();
    p->file = file;
    p->dir = file.empty() ? "." : fs::path(file).parent_path().string();
    if (p->dir.empty()) p->dir = ".";
    if (!j.is_object()) {
      c_.add("", "a pipeline must be a JSON object", "object", found_value(j));
      return nullptr;
    }
    check_keys(c_, j, "",
               {"pipeline", "schema", "seed", "threads", "block_rows", "plugins", "resources",
                "graphs", "graph_options", "schedule", "evaluation", "description", "meta"});
    canon_ = json::object();
    resolved_root_ = json::object();
    if (j.contains("meta")) resolved_root_["meta"] = j["meta"];
    top_settings(j, *p);
    plugins(j, *p);
    resources(j, *p);
    check_resource_dependencies(*p, c_.file, *c_.out);
    graphs(j, *p);
    schedule(j, *p);
    evaluation(j, *p);
    if (j.contains("description")) canon_["description"] = j["description"];
    if (j.contains("meta")) canon_["meta"] = j["meta"];
    p->canonical = canon_;
    if (p->evaluation.present && c_.out->empty()) check_evaluation(*p);
    return p;
  }

 private:
  int64_t int_setting(const json& j, const char* key, int64_t def, int64_t lo, int64_t hi) {
    const json* v = get(j, key);
    if (v == nullptr) return def;
    if (!v->is_number_integer() || v->get<int64_t>() < lo || v->get<int64_t>() > hi) {
      c_.add(pointer_join("", key), std::string("bad value for '") + key + "'",
             "int in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]", found_value(*v));
      return def;
    }
    return v->get<int64_t>();
  }

  void top_settings(const json& j, Pipeline& p) {
    const json* name = get(j, "pipeline");
    if (name != nullptr && !name->is_string()) {
      c_.add("/pipeline", "bad value for 'pipeline'", "string", found_value(*name));
    }
    p.name = name && name->is_string()
                 ? name->get<std::string>()
                 : (p.file.empty() ? "pipeline" : fs::path(p.file).stem().string());
    int64_t schema = int_setting(j, "schema", kSchemaVersion, kSchemaVersion, kSchemaVersion);
    p.seed = static_cast<uint64_t>(int_setting(j, "seed", 0, 0, INT64_MAX));
    p.threads = static_cast<int>(int_setting(j, "threads", kDefaultThreads, 1, 256));
    p.block_rows = int_setting(j, "block_rows", kDefaultBlockRows, 1, INT64_MAX);
    canon_["pipeline"] = p.name;
    canon_["schema"] = schema;
    canon_["seed"] = p.seed;
    canon_["threads"] = p.threads;
    canon_["block_rows"] = p.block_rows;
  }

  void plugins(const json& j, Pipeline& p) {
    canon_["plugins"] = json::array();
    const json* pl = get(j, "plugins");
    if (pl == nullptr) return;
    if (!pl->is_array()) {
      c_.add("/plugins", "'plugins' must be an array of names", "array", found_value(*pl));
      return;
    }
    for (size_t i = 0; i < pl->size(); ++i) {
      const json& e = (*pl)[i];
      std::string ptr = pointer_join("/plugins", i);
      if (!e.is_string()) {
        c_.add(ptr, "plugin name must be a string", "string", found_value(e));
        continue;
      }
      std::string name = e.get<std::string>();
      p.plugins.push_back(name);
      canon_["plugins"].push_back(name);
      if (!opt_.load_plugin) {
        c_.add(ptr, "plugin '" + name + "' cannot be loaded: no plugin loader is available");
        continue;
      }
      Status s;
      try {
        s = opt_.load_plugin(name, reg_);
      } catch (const std::exception& ex) {
        s = Status::error(ex.what());
      }
      if (!s.ok()) c_.add(ptr, "plugin '" + name + "' failed to load: " + s.message());
    }
  }

  void resources(const json& j, Pipeline& p) {
    canon_["resources"] = json::object();
    resolved_root_["resources"] = json::object();
    const json* rs = get(j, "resources");
    if (rs == nullptr) return;
    if (!rs->is_object()) {
      c_.add("/resources", "'resources' must be an object", "object", found_value(*rs));
      return;
    }
    for (auto it = rs->begin(); it != rs->end(); ++it) {
      std::string ptr = pointer_join("/resources", it.key());
      const json& r = it.value();
      ResourceSpec spec;
      spec.name = it.key();
      spec.pointer = ptr;
      if (!r.is_object()) {
        c_.add(ptr, "a resource must be an object {\"type\", \"params\"}", "object",
               found_value(r));
        p.resources.push_back(std::move(spec));
        continue;
      }
      check_keys(c_, r, ptr, {"type", "params", "doc"});
      const json* type = get(r, "type");
      if (type == nullptr || !type->is_string()) {
        c_.add(type ? pointer_join(ptr, "type") : ptr, "resource '" + spec.name + "' needs a type",
               "string", type ? found_value(*type) : "nothing");
      } else {
        spec.type = type->get<std::string>();
        spec.entry = reg_.acquire_resource(spec.type);
        if (!spec.entry) {
          c_.add(pointer_join(ptr, "type"), "unknown resource type '" + spec.type + "'",
                 "one of " + join_names(reg_.nearest_resource_names(spec.type, 3)),
                 "'" + spec.type + "'");
        } else {
          spec.params =
              resolve_params(c_, get(r, "params"), spec.entry->contract.params,
                             pointer_join(ptr, "params"), "", "resource '" + spec.name + "'");
        }
      }
      if (spec.params.is_null()) spec.params = json::object();
      json cr = {{"type", spec.type}, {"params", spec.params}};
      if (r.contains("doc")) cr["doc"] = r["doc"];
      canon_["resources"][spec.name] = cr;
      resolved_root_["resources"][spec.name] = cr;
      p.resources.push_back(std::move(spec));
    }
  }

  void graphs(const json& j, Pipeline& p) {
    canon_["graphs"] = json::object();
    const json* gs = get(j, "graphs");
    if (gs == nullptr) {
      c_.add("", "missing required key 'graphs'", "object of graphs", "nothing");
      return;
    }
    if (!gs->is_object()) {
      c_.add("/graphs", "'graphs' must be an object of named node lists", "object",
             found_value(*gs));
      return;
    }
    const json* gopts = get(j, "graph_options");
    if (gopts != nullptr && !gopts->is_object()) {
      c_.add("/graph_options", "'graph_options' must be an object", "object", found_value(*gopts));
      gopts = nullptr;
    }
    if (gopts != nullptr) {
      canon_["graph_options"] = json::object();
      for (auto it = gopts->begin(); it != gopts->end(); ++it) {
        std::string ptr = pointer_join("/graph_options", it.key());
        if (!gs->contains(it.key())) {
          std::vector<std::string> names;
          for (auto g = gs->begin(); g != gs->end(); ++g) names.push_back(g.key());
          c_.add(ptr, "options for unknown graph '" + it.key() + "'",
                 "one of " + join_names(nearest_names(it.key(), names)), "'" + it.key() + "'");
        }
        if (it.value().is_object()) check_keys(c_, it.value(), ptr, {"block_rows"});
      }
    }
    for (auto it = gs->begin(); it != gs->end(); ++it) {
      GraphSpec g;
      g.name = it.key();
      g.block_rows = p.block_rows;
      if (gopts != nullptr) {
        const json* o = get(*gopts, it.key().c_str());
        if (o != nullptr && o->is_object()) {
          const json* br = get(*o, "block_rows");
          if (br != nullptr) {
            if (br->is_number_integer() && br->get<int64_t>() >= 1)
              g.block_rows = br->get<int64_t>();
            else
              c_.add(pointer_join(pointer_join("/graph_options", it.key()), "block_rows"),
                     "bad value for 'block_rows'", "int >= 1", found_value(*br));
          }
          canon_["graph_options"][it.key()] = {{"block_rows", g.block_rows}};
        }
      }
      graph(it.value(), pointer_join("/graphs", it.key()), p, g);
      p.graphs.push_back(std::move(g));
    }
  }

  void graph(const json& nodes, const std::string& gptr, Pipeline& p, GraphSpec& g) {
    json cnodes = json::array();
    if (!nodes.is_array()) {
      c_.add(gptr, "a graph must be an array of nodes", "array", found_value(nodes));
      canon_["graphs"][g.name] = cnodes;
      return;
    }
    // Pass 1: ids and operators.
    std::map<std::string, size_t> first_at;
    for (size_t i = 0; i < nodes.size(); ++i) {
      const json& n = nodes[i];
      std::string ptr = pointer_join(gptr, i);
      NodeSpec ns;
      ns.pointer = ptr;
      if (!n.is_object()) {
        c_.add(ptr, "a node must be an object", "object", found_value(n));
        g.nodes.push_back(std::move(ns));
        continue;
      }
      const json* id = get(n, "id");
      if (id == nullptr || !id->is_string() || id->get<std::string>().empty()) {
        c_.add(id ? pointer_join(ptr, "id") : ptr, "node needs a non-empty string 'id'", "string",
               id ? found_value(*id) : "nothing");
        ns.id = "#" + std::to_string(i);
      } else {
        ns.id = id->get<std::string>();
        auto [at, fresh] = first_at.emplace(ns.id, i);
        if (!fresh)
          c_.add(pointer_join(ptr, "id"), "duplicate node id '" + ns.id + "'",
                 "an id unique in graph '" + g.name + "'",
                 "also at " + pointer_join(gptr, at->second), ns.id);
      }
      check_keys(c_, n, ptr, {"id", "op", "in", "params", "uses", "doc"}, ns.id);
      const json* op = get(n, "op");
      if (op == nullptr || !op->is_string()) {
        c_.add(op ? pointer_join(ptr, "op") : ptr, "node needs an operator name 'op'", "string",
               op ? found_value(*op) : "nothing", ns.id);
      } else {
        ns.op = op->get<std::string>();
        ns.entry = reg_.acquire_operator(ns.op);
        if (!ns.entry)
          c_.add(pointer_join(ptr, "op"), "unknown operator '" + ns.op + "'",
                 "one of " + join_names(reg_.nearest_operator_names(ns.op, 3)), "'" + ns.op + "'",
                 ns.id);
      }
      g.nodes.push_back(std::move(ns));
    }
    // Pass 2: params, uses, inputs.
    std::vector<PendingEdge> edges;
    std::vector<std::string> ids;
    for (const auto& ns : g.nodes) ids.push_back(ns.id);
    std::vector<std::string> rnames;
    for (const auto& r : p.resources) rnames.push_back(r.name);
    for (size_t i = 0; i < g.nodes.size(); ++i) {
      NodeSpec& ns = g.nodes[i];
      const json& n = nodes[i];
      json cn = json::object();
      cn["id"] = ns.id;
      cn["op"] = ns.op;
      if (!n.is_object() || !ns.entry) {
        cnodes.push_back(cn);
        continue;
      }
      const OperatorContract& oc = ns.entry->contract;
      ns.params =
          resolve_params(c_, get(n, "params"), oc.params, pointer_join(ns.pointer, "params"), ns.id,
                         "operator '" + oc.name + "'");
      if (ns.params.is_null()) ns.params = json::object();
      // uses
      json cuses = json::object();
      ns.resources.assign(oc.resources.size(), -1);
      const json* uses = get(n, "uses");
      std::string uptr = pointer_join(ns.pointer, "uses");
      if (uses != nullptr && !uses->is_object()) {
        c_.add(uptr, "'uses' must map resource slots to resource names", "object",
               found_value(*uses), ns.id);
        uses = nullptr;
      }
      if (uses != nullptr) {
        std::vector<std::string> slots;
        for (const auto& r : oc.resources) slots.push_back(r.slot);
        for (auto it = uses->begin(); it != uses->end(); ++it) {
          if (oc.find_resource(it.key()) == nullptr)
            c_.add(pointer_join(uptr, it.key()),
                   "operator '" + oc.name + "' has no resource slot '" + it.key() + "'",
                   slots.empty() ? "no slots" : "one of " + join_names(slots), "'" + it.key() + "'",
                   ns.id);
        }
      }
      for (size_t s = 0; s < oc.resources.size(); ++s) {
        const ResourceUse& ru = oc.resources[s];
        const json* v = uses ? get(*uses, ru.slot.c_str()) : nullptr;
        std::string sptr = pointer_join(uptr, ru.slot);
        std::string rname;
        if (v != nullptr) {
          if (!v->is_string()) {
            c_.add(sptr, "resource slot '" + ru.slot + "' must name a resource", "string",
                   found_value(*v), ns.id);
            continue;
          }
          rname = v->get<std::string>();
        } else if (p.resource_index(ru.slot) >= 0) {
          rname = ru.slot;  // default binding: the resource named like the slot
        } else {
          c_.add(uptr, "resource slot '" + ru.slot + "' is not bound",
                 "a resource of type " + ru.type_key, "nothing", ns.id);
          continue;
        }
        int ri = p.resource_index(rname);
        if (ri < 0) {
          c_.add(sptr, "unknown resource '" + rname + "'",
                 rnames.empty() ? "a resource declared under /resources"
                                : "one of " + join_names(nearest_names(rname, rnames)),
                 "'" + rname + "'", ns.id);
          continue;
        }
        const ResourceSpec& rs = p.resources[static_cast<size_t>(ri)];
        if (ru.type_key != "*" && !rs.type.empty() && rs.type != ru.type_key) {
          c_.add(v ? sptr : uptr,
                 "resource '" + rname + "' has the wrong type for slot '" + ru.slot + "'",
                 ru.type_key, rs.type, ns.id);
          continue;
        }
        ns.resources[s] = ri;
        cuses[ru.slot] = rname;
      }
      // inputs
      json cin = json::object();
      ns.inputs.assign(oc.inputs.size(), InputSource{});
      const json* in = get(n, "in");
      std::string iptr = pointer_join(ns.pointer, "in");
      if (in != nullptr && !in->is_object()) {
        c_.add(iptr, "'in' must map input ports to \"node.port\"", "object", found_value(*in),
               ns.id);
        in = nullptr;
      }
      std::vector<std::string> in_names;
      for (const auto& pi : oc.inputs) in_names.push_back(pi.name);
      if (in != nullptr) {
        for (auto it = in->begin(); it != in->end(); ++it) {
          std::string ptr = pointer_join(iptr, it.key());
          int port = oc.input_index(it.key());
          if (port < 0) {
            c_.add(ptr, "operator '" + oc.name + "' has no input port '" + it.key() + "'",
                   in_names.empty() ? "no inputs"
                                    : "one of " + join_names(nearest_names(it.key(), in_names)),
                   "'" + it.key() + "'", ns.id, it.key());
            continue;
          }
          std::string from;
          bool delayed = false;
          const json& v = it.value();
          if (v.is_string()) {
            from = v.get<std::string>();
          } else if (v.is_object()) {
            check_keys(c_, v, ptr, {"from", "delay"}, ns.id);
            const json* f = get(v, "from");
            if (f == nullptr || !f->is_string()) {
              c_.add(ptr, "input '" + it.key() + "' needs \"from\": \"node.port\"", "\"node.port\"",
                     f ? found_value(*f) : "nothing", ns.id, it.key());
              continue;
            }
            from = f->get<std::string>();
            const json* d = get(v, "delay");
            if (d != nullptr) {
              if (!d->is_number_integer() || (d->get<int64_t>() != 1 && d->get<int64_t>() != 0)) {
                c_.add(pointer_join(ptr, "delay"), "unsupported delay for input '" + it.key() + "'",
                       "0 or 1 (ticks)", found_value(*d), ns.id, it.key());
                continue;
              }
              delayed = d->get<int64_t>() == 1;
            }
          } else {
            c_.add(ptr, "input '" + it.key() + "' must be \"node.port\" or {\"from\", \"delay\"}",
                   "\"node.port\"", found_value(v), ns.id, it.key());
            continue;
          }
          auto dot = from.rfind('.');
          if (dot == std::string::npos || dot == 0 || dot + 1 == from.size()) {
            c_.add(ptr, "input '" + it.key() + "' must name a source as \"node.port\"",
                   "\"node.port\"", "\"" + from + "\"", ns.id, it.key());
            continue;
          }
          edges.push_back(PendingEdge{static_cast<int>(i), port, from.substr(0, dot),
                                      from.substr(dot + 1), delayed, ptr});
          cin[it.key()] = delayed ? json{{"from", from}, {"delay", 1}} : json(from);
        }
      }
      cn["in"] = cin;
      cn["params"] = ns.params;
      cn["uses"] = cuses;
      if (n.contains("doc")) cn["doc"] = n["doc"];
      cnodes.push_back(cn);
    }
    canon_["graphs"][g.name] = cnodes;
    // Resolve edges.
    for (const auto& e : edges) {
      NodeSpec& dst = g.nodes[static_cast<size_t>(e.node)];
      const PortSpec& ip = dst.contract().inputs[static_cast<size_t>(e.port_in)];
      int src = g.node_index(e.src_node);
      if (src < 0) {
        c_.add(e.ptr, "input '" + ip.name + "' reads unknown node '" + e.src_node + "'",
               "one of " + join_names(nearest_names(e.src_node, ids)), "'" + e.src_node + "'",
               dst.id, ip.name);
        continue;
      }
      const NodeSpec& sn = g.nodes[static_cast<size_t>(src)];
      if (!sn.entry) continue;  // already reported
      int sport = sn.contract().output_index(e.src_port);
      if (sport < 0) {
        std::vector<std::string> outs;
        for (const auto& op : sn.contract().outputs) outs.push_back(op.name);
        c_.add(
            e.ptr, "node '" + sn.id + "' (" + sn.op + ") has no output port '" + e.src_port + "'",
            outs.empty() ? "no outputs" : "one of " + join_names(nearest_names(e.src_port, outs)),
            "'" + e.src_port + "'", dst.id, ip.name);
        continue;
      }
      const PortSpec& op = sn.contract().outputs[static_cast<size_t>(sport)];
      if (op.type_key != ip.type_key) {
        c_.add(e.ptr, "type mismatch on input '" + ip.name + "'", ip.type_key, op.type_key, dst.id,
               ip.name);
        continue;
      }
      dst.inputs[static_cast<size_t>(e.port_in)] = InputSource{src, sport, e.delayed};
    }
    // Unconnected inputs.
    std::set<std::pair<int, int>> connected;
    for (const auto& e : edges) connected.insert({e.node, e.port_in});
    for (size_t i = 0; i < g.nodes.size(); ++i) {
      const NodeSpec& ns = g.nodes[i];
      if (!ns.entry) continue;
      for (size_t k = 0; k < ns.contract().inputs.size(); ++k) {
        const PortSpec& ip = ns.contract().inputs[k];
        if (!ip.optional && !connected.count({static_cast<int>(i), static_cast<int>(k)}))
          c_.add(pointer_join(ns.pointer, "in"), "input '" + ip.name + "' is not connected",
                 "\"node.port\" of type " + ip.type_key, "nothing", ns.id, ip.name);
      }
    }
    order_and_check(p, g, gptr);
  }

  void order_and_check(Pipeline& p, GraphSpec& g, const std::string& gptr) {
    const size_t n = g.nodes.size();
    g.preds.assign(n, {});
    std::vector<std::vector<int>> succ(n);
    for (size_t i = 0; i < n; ++i) {
      for (const auto& in : g.nodes[i].inputs) {
        if (in.node < 0 || in.delayed) continue;
        auto& pr = g.preds[i];
        if (std::find(pr.begin(), pr.end(), in.node) == pr.end()) {
          pr.push_back(in.node);
          succ[static_cast<size_t>(in.node)].push_back(static_cast<int>(i));
        }
      }
    }
    // Cycles: DFS with colours; each back edge prints its cycle.
    std::vector<int> colour(n, 0), stack;
    bool cyclic = false;
    std::function<void(int)> dfs = [&](int u) {
      colour[static_cast<size_t>(u)] = 1;
      stack.push_back(u);
      for (int v : succ[static_cast<size_t>(u)]) {
        if (colour[static_cast<size_t>(v)] == 0) {
          dfs(v);
        } else if (colour[static_cast<size_t>(v)] == 1) {
          cyclic = true;
          std::string path;
          auto it = std::find(stack.begin(), stack.end(), v);
          for (; it != stack.end(); ++it) path += g.nodes[static_cast<size_t>(*it)].id + " -> ";
          path += g.nodes[static_cast<size_t>(v)].id;
          c_.add(gptr, "cycle in graph '" + g.name + "': " + path,
                 "a DAG (use {\"from\": ..., \"delay\": 1} for previous-tick values)", path,
                 g.nodes[static_cast<size_t>(v)].id);
        }
      }
      stack.pop_back();
      colour[static_cast<size_t>(u)] = 2;
    };
    for (size_t i = 0; i < n; ++i)
      if (colour[i] == 0) dfs(static_cast<int>(i));
    if (cyclic) return;
    // Topological order (stable: declaration order among ready nodes).
    std::vector<int> indeg(n, 0);
    for (size_t i = 0; i < n; ++i) indeg[i] = static_cast<int>(g.preds[i].size());
    std::vector<bool> done(n, false);
    for (size_t round = 0; round < n; ++round) {
      for (size_t i = 0; i < n; ++i) {
        if (!done[i] && indeg[i] == 0) {
          done[i] = true;
          g.topo.push_back(static_cast<int>(i));
          for (int v : succ[i]) --indeg[static_cast<size_t>(v)];
          break;
        }
      }
    }
    shapes(p, g);
    races(p, g, succ);
  }

  void shapes(Pipeline& p, GraphSpec& g) {
    auto unify = [&](NodeSpec& ns, size_t k, bool report) {
      const InputSource& in = ns.inputs[k];
      const PortSpec& ip = ns.contract().inputs[k];
      if (in.node < 0 || ip.shape.empty()) return;
      const NodeSpec& src = g.nodes[static_cast<size_t>(in.node)];
      if (!src.entry || src.out_known.empty() || !src.out_known[static_cast<size_t>(in.port)])
        return;
      const Shape& s = src.out_shapes[static_cast<size_t>(in.port)];
      std::string ptr = pointer_join(pointer_join(ns.pointer, "in"), ip.name);
      if (s.rank() != static_cast<int>(ip.shape.size())) {
        if (report)
          c_.add(ptr, "shape mismatch on input '" + ip.name + "' (rank)", shape_text(ip.shape),
                 s.to_string(), ns.id, ip.name);
        return;
      }
      for (int d = 0; d < s.rank(); ++d) {
        const std::string& dim = ip.shape[static_cast<size_t>(d)];
        auto v = eval_dim(dim, ns.symbols);
        if (v) {
          if (*v != s[d] && report) {
            std::vector<std::string> exp;
            for (const auto& x : ip.shape) {
              auto e = eval_dim(x, ns.symbols);
              exp.push_back(e ? std::to_string(*e) : x);
            }
            c_.add(ptr,
                   "shape mismatch on input '" + ip.name + "' at dim " + std::to_string(d) + " (" +
                       dim + ")",
                   shape_text(exp), s.to_string(), ns.id, ip.name);
            return;
          }
        } else if (dim != "?" && dim_symbols(dim).size() == 1 && dim == dim_symbols(dim)[0]) {
          (void)ns.symbols.bind(dim, s[d]);
        }
      }
    };
    for (int idx : g.topo) {
      NodeSpec& ns = g.nodes[static_cast<size_t>(idx)];
      if (!ns.entry) continue;
      const OperatorContract& oc = ns.contract();
      if (oc.bind) {
        BindContext bc;
        bc.params = &ns.params;
        for (size_t s = 0; s < oc.resources.size(); ++s) {
          int ri = ns.resources[s];
          bc.resource_params.emplace_back(
              oc.resources[s].slot,
              ri >= 0 ? &p.resources[static_cast<size_t>(ri)].params : nullptr);
        }
        Status st;
        try {
          st = oc.bind(bc, ns.symbols);
        } catch (const std::exception& e) {
          st = Status::error(std::string("shape binder threw: ") + e.what());
        }
        if (!st.ok()) c_.add(ns.pointer, "cannot bind shapes: " + st.message(), "", "", ns.id);
      }
      for (size_t k = 0; k < ns.inputs.size(); ++k)
        if (!ns.inputs[k].delayed) unify(ns, k, true);
      ns.out_shapes.assign(oc.outputs.size(), Shape());
      ns.out_known.assign(oc.outputs.size(), false);
      for (size_t o = 0; o < oc.outputs.size(); ++o) {
        const PortSpec& op = oc.outputs[o];
        if (value_kind_of(op.type_key) != ValueKind::kTensor || op.shape.empty()) continue;
        Shape s;
        bool known = static_cast<int>(op.shape.size()) <= Shape::kMaxRank;
        for (const auto& dim : op.shape) {
          auto v = eval_dim(dim, ns.symbols);
          if (!v) {
            known = false;
            break;
          }
          s.push_back(*v);
        }
        ns.out_known[o] = known;
        if (known) ns.out_shapes[o] = s;
      }
    }
    // Delayed inputs are checked once every node's output shape is known.
    for (int idx : g.topo) {
      NodeSpec& ns = g.nodes[static_cast<size_t>(idx)];
      if (!ns.entry) continue;
      for (size_t k = 0; k < ns.inputs.size(); ++k)
        if (ns.inputs[k].delayed) unify(ns, k, true);
    }
  }

  void races(Pipeline& p, GraphSpec& g, const std::vector<std::vector<int>>& succ) {
    const size_t n = g.nodes.size();
    std::vector<std::vector<bool>> reach(n, std::vector<bool>(n, false));
    for (auto it = g.topo.rbegin(); it != g.topo.rend(); ++it) {
      size_t u = static_cast<size_t>(*it);
      for (int v : succ[u]) {
        reach[u][static_cast<size_t>(v)] = true;
        for (size_t w = 0; w < n; ++w)
          if (reach[static_cast<size_t>(v)][w]) reach[u][w] = true;
      }
    }
    struct Touch {
      int node;
      size_t slot;
      Access access;
    };
    std::map<int, std::vector<Touch>> by_resource;
    for (size_t i = 0; i < n; ++i) {
      const NodeSpec& ns = g.nodes[i];
      if (!ns.entry) continue;
      for (size_t s = 0; s < ns.resources.size(); ++s)
        if (ns.resources[s] >= 0)
          by_resource[ns.resources[s]].push_back(
              Touch{static_cast<int>(i), s, ns.contract().resources[s].access});
    }
    for (const auto& [ri, touches] : by_resource) {
      for (size_t a = 0; a < touches.size(); ++a) {
        for (size_t b = a + 1; b < touches.size(); ++b) {
          const Touch& x = touches[a];
          const Touch& y = touches[b];
          if (x.node == y.node) continue;
          if (x.access == Access::kRead && y.access == Access::kRead) continue;
          size_t u = static_cast<size_t>(x.node), v = static_cast<size_t>(y.node);
          if (reach[u][v] || reach[v][u]) continue;
          const NodeSpec& nx = g.nodes[u];
          const NodeSpec& ny = g.nodes[v];
          const std::string& rname = p.resources[static_cast<size_t>(ri)].name;
          c_.add(
              pointer_join(pointer_join(ny.pointer, "uses"), ny.contract().resources[y.slot].slot),
              "resource race on '" + rname + "': '" + nx.id + "' (" +
                  std::string(access_name(x.access)) + ") and '" + ny.id + "' (" +
                  std::string(access_name(y.access)) + ") have no path between them",
              "a path between nodes that touch '" + rname + "' where one writes",
              "independent nodes '" + nx.id + "' and '" + ny.id + "'", ny.id);
        }
      }
    }
  }

  bool schedule_entry(const json& e, const std::string& ptr, Pipeline& p, ScheduleEntry* out,
                      json* canon) {
    std::vector<std::string> gnames;
    for (const auto& g : p.graphs) gnames.push_back(g.name);
    std::string gname;
    json repeat = 1;
    if (e.is_string()) {
      gname = e.get<std::string>();
    } else if (e.is_object()) {
      check_keys(c_, e, ptr, {"graph", "repeat"});
      const json* gg = get(e, "graph");
      if (gg == nullptr || !gg->is_string()) {
        c_.add(ptr, "schedule entry needs \"graph\"", "string", gg ? found_value(*gg) : "nothing");
        return false;
      }
      gname = gg->get<std::string>();
      if (const json* r = get(e, "repeat")) repeat = *r;
    } else {
      c_.add(ptr, "schedule entry must be a graph name or {\"graph\", \"repeat\"}",
             "string or object", found_value(e));
      return false;
    }
    out->graph = p.graph_index(gname);
    bool ok = true;
    if (out->graph < 0) {
      c_.add(e.is_object() ? pointer_join(ptr, "graph") : ptr,
             "schedule names unknown graph '" + gname + "'",
             "one of " + join_names(nearest_names(gname, gnames)), "'" + gname + "'");
      ok = false;
    }
    if (repeat.is_number_integer() && repeat.get<int64_t>() >= 0) {
      out->repeat = repeat.get<int64_t>();
    } else if (repeat.is_string()) {
      auto v = resolve_ref(resolved_root_, repeat.get<std::string>());
      if (!v || *v < 0) {
        c_.add(pointer_join(ptr, "repeat"),
               "repeat reference '" + repeat.get<std::string>() + "' does not name an integer",
               "a dotted path to an int >= 0, e.g. resources.env.params.max_cycles",
               "'" + repeat.get<std::string>() + "'");
        ok = false;
      } else {
        out->repeat = *v;
      }
    } else {
      c_.add(pointer_join(ptr, "repeat"), "bad repeat", "int >= 0 or a dotted reference",
             found_value(repeat));
      ok = false;
    }
    *canon = {{"graph", gname}, {"repeat", repeat}};
    return ok;
  }

  void schedule(const json& j, Pipeline& p) {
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
      canon_["schedule"] = cs;
      return;
    }
    if (!s->is_object()) {
      c_.add("/schedule", "'schedule' must be an object", "object", found_value(*s));
      return;
    }
    check_keys(c_, *s, "/schedule", {"episodes", "episode", "every"});
    json ep = 1;
    if (const json* e = get(*s, "episodes")) ep = *e;
    if (ep.is_number_integer() && ep.get<int64_t>() >= 0) {
      sc.episodes = ep.get<int64_t>();
    } else if (ep.is_string() && resolve_ref(resolved_root_, ep.get<std::string>())) {
      sc.episodes = *resolve_ref(resolved_root_, ep.get<std::string>());
    } else {
      c_.add("/schedule/episodes", "bad episode count", "int >= 0 or a dotted reference",
             found_value(ep));
    }
    cs["episodes"] = ep;
    cs["episode"] = json::array();
    if (const json* list = get(*s, "episode")) {
      if (!list->is_array()) {
        c_.add("/schedule/episode", "'episode' must be an array of entries", "array",
               found_value(*list));
      } else {
        for (size_t i = 0; i < list->size(); ++i) {
          ScheduleEntry se;
          json c;
          if (schedule_entry((*list)[i], pointer_join("/schedule/episode", i), p, &se, &c))
            sc.episode.push_back(se);
          cs["episode"].push_back(c);
        }
      }
    }
    cs["every"] = json::array();
    if (const json* ev = get(*s, "every")) {
      if (!ev->is_array()) {
        c_.add("/schedule/every", "'every' must be an array of {\"episodes\": K, \"run\": [...]}",
               "array", found_value(*ev));
      } else {
        for (size_t i = 0; i < ev->size(); ++i) {
          const json& e = (*ev)[i];
          std::string ptr = pointer_join("/schedule/every", i);
          if (!e.is_object()) {
            c_.add(ptr, "bad 'every' entry", "{\"episodes\": K, \"run\": [...]}", found_value(e));
            continue;
          }
          check_keys(c_, e, ptr, {"episodes", "run"});
          EveryEntry ee;
          const json* k = get(e, "episodes");
          if (k == nullptr || !k->is_number_integer() || k->get<int64_t>() < 1) {
            c_.add(k ? pointer_join(ptr, "episodes") : ptr, "bad 'every' period", "int >= 1",
                   k ? found_value(*k) : "nothing");
          } else {
            ee.episodes = k->get<int64_t>();
          }
          json ce = {{"episodes", ee.episodes}, {"run", json::array()}};
          const json* run = get(e, "run");
          if (run == nullptr || !run->is_array()) {
            c_.add(run ? pointer_join(ptr, "run") : ptr, "'every' entry needs a 'run' array",
                   "array", run ? found_value(*run) : "nothing");
          } else {
            for (size_t r = 0; r < run->size(); ++r) {
              ScheduleEntry se;
              json c;
              if (schedule_entry((*run)[r], pointer_join(pointer_join(ptr, "run"), r), p, &se, &c))
                ee.run.push_back(se);
              ce["run"].push_back(c);
            }
          }
          sc.every.push_back(std::move(ee));
          cs["every"].push_back(ce);
        }
      }
    }
    canon_["schedule"] = cs;
  }

  // The "evaluation" section: its own keys here; the derived evaluation pipeline is validated
  // once the rest of the pipeline is clean (check_evaluation).
  void evaluation(const json& j, Pipeline& p) {
    const json* e = get(j, "evaluation");
    if (e == nullptr) return;
    EvaluationSpec& ev = p.evaluation;
    ev.present = true;
    if (!e->is_object()) {
      c_.add("/evaluation", "'evaluation' must be an object", "object", found_value(*e));
      return;
    }
    check_keys(c_, *e, "/evaluation",
               {"episodes", "max_envs", "carry", "set", "envs", "schedule", "log", "doc"});
    auto count = [&](const char* key, int64_t def, int64_t hi) {
      const json* v = get(*e, key);
      if (v == nullptr) return def;
      if (!v->is_number_integer() || v->get<int64_t>() < 1 || v->get<int64_t>() > hi) {
        c_.add(pointer_join("/evaluation", key), std::string("bad value for '") + key + "'",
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
        c_.add(ptr, what + " must be a resource name", "string", found_value(v));
        return false;
      }
      *out = v.get<std::string>();
      if (p.resource_index(*out) < 0) {
        c_.add(ptr, what + " names unknown resource '" + *out + "'",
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
        c_.add("/evaluation/carry", "'carry' must be an array of resource names", "array",
               found_value(*carry));
      } else {
        for (size_t i = 0; i < carry->size(); ++i) {
          std::string name;
          std::string ptr = pointer_join("/evaluation/carry", i);
          if (!resource_name((*carry)[i], ptr, "'carry'", &name)) continue;
          if (std::find(ev.carry.begin(), ev.carry.end(), name) != ev.carry.end()) {
            c_.add(ptr, "resource '" + name + "' is carried twice", "each resource once",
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
        c_.add("/evaluation/set", "'set' must map dotted paths to values", "object",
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
        c_.add("/evaluation/envs", "'envs' must be the dotted path of the env count",
               "string, e.g. resources.env.params.envs", found_value(*envs));
      } else {
        ev.envs = envs->get<std::string>();
        ce["envs"] = ev.envs;
      }
    }
    if (const json* sc = get(*e, "schedule")) {
      if (!sc->is_object()) {
        c_.add("/evaluation/schedule", "'schedule' must be {\"episode\": [...]}", "object",
               found_value(*sc));
      } else {
        check_keys(c_, *sc, "/evaluation/schedule", {"episode"});
        const json* list = get(*sc, "episode");
        if (list == nullptr || !list->is_array()) {
          c_.add(list ? "/evaluation/schedule/episode" : "/evaluation/schedule",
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
    canon_["evaluation"] = ce;
  }

  // Derives the evaluation pipeline and validates it; its problems are reported under
  // /evaluation (the override, "envs" or schedule entry behind each, else /evaluation itself).
  void check_evaluation(const Pipeline& p) {
    const EvaluationSpec& ev = p.evaluation;
    DerivedEvaluation d;
    if (!derive_evaluation(p.canonical, ev, ev.episodes, p.seed, c_.file, &d, *c_.out)) return;
    LoadOptions nested;
    nested.load_plugin = opt_.load_plugin;
    LoadResult r = load_pipeline_json(d.j, reg_, nested, c_.file, p.dir);
    for (const auto& diag : r.diagnostics)
      c_.out->push_back(map_evaluation_diagnostic(diag, ev, d));
    if (!r.ok()) return;
    const Pipeline& q = *r.pipeline;
    for (size_t i = 0; i < ev.carry.size(); ++i) {
      const std::string& name = ev.carry[i];
      const ResourceSpec& a = p.resources[static_cast<size_t>(p.resource_index(name))];
      int qi = q.resource_index(name);
      if (qi < 0 || q.resources[static_cast<size_t>(qi)].type != a.type)
        c_.add(pointer_join("/evaluation/carry", i),
               "carried resource '" + name + "' has another type in the evaluation pipeline",
               a.type, qi < 0 ? "nothing" : q.resources[static_cast<size_t>(qi)].type);
    }
  }

  Registry& reg_;
  const LoadOptions& opt_;
  Ctx c_;
  json canon_;
  json resolved_root_;
};

bool read_file(const std::string& path, std::string* out) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return false;
  std::stringstream ss;
  ss << f.rdbuf();
  *out = ss.str();
  return true;
}

}  // namespace

LoadResult load_pipeline_json(const json& input, Registry& registry, const LoadOptions& options,
                              const std::string& file, const std::string& dir) {
  LoadResult res;
  json j = input;
  if (!resolve_extends(j, file, dir, res.diagnostics)) return res;
  if (j.is_object()) {
    if (options.seed) j["seed"] = *options.seed;
    if (options.threads) j["threads"] = *options.threads;
  }
  for (const auto& o : options.sets) {
    std::string m = apply_override(j, o);
    if (!m.empty())
      res.diagnostics.push_back(Diagnostic{
          "<--set>", dotted_to_pointer(o.path),
          "cannot apply --set " + o.path + "=" + o.value + ": " + m, "", "", "", "", "", 0, 0});
  }
  res.merged = j;
  if (!res.diagnostics.empty()) return res;
  Validator v(registry, options, Ctx{file, &res.diagnostics});
  auto p = v.run(j, file);
  if (p && res.diagnostics.empty()) res.pipeline = std::move(p);
  return res;
}

LoadResult load_pipeline_file(const std::string& path, Registry& registry,
                              const LoadOptions& options) {
  LoadResult res;
  std::string text;
  if (!read_file(path, &text)) {
    res.diagnostics.push_back(Diagnostic{path, "", "cannot read pipeline file", "a readable file",
                                         path, "", "", "", 0, 0});
    return res;
  }
  auto j = parse_json_text(text, path, res.diagnostics);
  if (!j) return res;
  Diagnostics dups = std::move(res.diagnostics);
  std::string dir = fs::path(path).parent_path().string();
  res = load_pipeline_json(*j, registry, options, path, dir.empty() ? "." : dir);
  if (!dups.empty()) {
    res.diagnostics.insert(res.diagnostics.begin(), dups.begin(), dups.end());
    res.pipeline.reset();
  }
  return res;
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

}  // namespace mf
