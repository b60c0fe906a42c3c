#include "graph/pipeline.h"

#include <algorithm>
#include <charconv>
#include <exception>
#include <filesystem>
#include <map>
#include <set>

#include "base/json_read.h"
#include "graph/json_util.h"
#include "graph/pipeline_extends.h"
#include "graph/validate/context.h"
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
  auto cb = [&](int depth, json::parse_event_t ev, json& parsed) -> bool {
    using E = json::parse_event_t;
    if ((ev == E::object_start || ev == E::array_start || ev == E::value) && !st.empty() &&
        st.back().array)
      ++st.back().index;
    check_json_depth(depth, ev);  // stops the parse: `st` then points at the too-deep value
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
  } catch (const JsonDepthError& e) {
    out.push_back(Diagnostic::at(file, frames_pointer(st), e.what(),
                                 "at most " + std::to_string(kMaxJsonDepth) + " levels", "more"));
    return std::nullopt;
  } catch (const json::out_of_range& e) {
    // The parser gives no position here; the value being read is the next element of the
    // innermost array, or the value of the last key of the innermost object.
    if (!st.empty() && st.back().array) ++st.back().index;
    out.push_back(Diagnostic::at(file, frames_pointer(st), json_error_text(e)));
    return std::nullopt;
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
// Dotted paths, shared with the validation passes (graph/validate/context.h).
namespace validate {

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

std::optional<size_t> index_value(const std::string& s) {
  size_t v = 0;
  if (!is_index(s)) return std::nullopt;
  auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || end != s.data() + s.size()) return std::nullopt;
  return v;
}

}  // namespace validate

using validate::index_value;
using validate::is_index;
using validate::split_dots;

std::string apply_path(json& j, const std::string& path, const json& value, std::string* resolved) {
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
        const std::optional<size_t> v = index_value(part);  // nullopt: beyond size_t, so too big
        if (v) idx = *v;
        if (!v || idx >= cur->size())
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
        const std::optional<size_t> v = index_value(part);
        if (v && *v < cur->size()) next = &(*cur)[*v];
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

namespace {

std::string dotted_to_pointer(const std::string& path) {
  std::string p;
  for (const auto& part : split_dots(path)) p = pointer_join(p, part);
  return p;
}

// Valid UTF-8, as JSON strings must be: nlohmann's dump checks it (type_error 316), and would
// throw later, when the pipeline is written, if a string of an override were not.
bool is_utf8(const std::string& text, std::string* problem) {
  try {
    (void)json(text).dump();
    return true;
  } catch (const json::type_error& e) {
    *problem = json_error_text(e);
    return false;
  }
}

// The value of an override: JSON text, else the text as a string. A JSON value nested deeper
// than kMaxJsonDepth is refused rather than taken as a string: that is not what was meant.
std::string override_value(const std::string& text, json* out) {
  try {
    *out = json::parse(text, [](int depth, json::parse_event_t ev, json&) {
      check_json_depth(depth, ev);
      return true;
    });
  } catch (const JsonDepthError& e) {
    return "the value's " + std::string(e.what());
  } catch (const json::exception&) {
    *out = text;
  }
  return "";
}

}  // namespace

std::string apply_override(json& j, const Override& o) {
  std::string problem;
  if (!is_utf8(o.path, &problem)) return "the path is not valid UTF-8: " + problem;
  if (!is_utf8(o.value, &problem)) return "the value is not valid UTF-8: " + problem;
  // Every part of the path can add a level of nesting.
  const size_t parts = static_cast<size_t>(std::count(o.path.begin(), o.path.end(), '.')) + 1;
  if (parts > static_cast<size_t>(kMaxJsonDepth))
    return "the path has " + std::to_string(parts) + " parts, more than the " +
           std::to_string(kMaxJsonDepth) + " levels a pipeline may nest";
  json value;
  if (std::string m = override_value(o.value, &value); !m.empty()) return m;
  return apply_path(j, o.path, value, nullptr);
}

namespace {

// An override as a message shows it: bytes that are not UTF-8 replaced by U+FFFD (a diagnostic
// may be written as JSON), and a long one cut (a path of 65,000 parts is not worth printing).
std::string shown(const std::string& text) {
  constexpr size_t kShown = 160;
  std::string s = text.size() > kShown
                      ? text.substr(0, kShown) + "... (" + std::to_string(text.size()) + " bytes)"
                      : text;
  std::string problem;
  if (is_utf8(s, &problem)) return s;
  s = json(s).dump(-1, ' ', false, json::error_handler_t::replace);
  return s.substr(1, s.size() - 2);  // without the quotes dump adds
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// The load: one explicit sequence of steps, each a pass in graph/validate/ (context.h).

namespace {

std::shared_ptr<Pipeline> validate_pipeline(Registry& registry, const LoadOptions& options,
                                            const json& j, const std::string& file,
                                            Diagnostics& out) {
  auto p = std::make_shared<Pipeline>();
  p->file = file;
  p->dir = file.empty() ? "." : fs::path(file).parent_path().string();
  if (p->dir.empty()) p->dir = ".";
  validate::Context cx{registry, options, file, &out};
  if (!j.is_object()) {
    cx.add("", "a pipeline must be a JSON object", "object", validate::found_value(j));
    return nullptr;
  }
  validate::top_level(cx, j, *p);
  // Plugins load before any operator or resource type is looked up: they register those types.
  validate::load_plugins(cx, validate::plugin_list(cx, j, *p));
  validate::resources(cx, j, *p);
  check_resource_dependencies(*p, cx.file, *cx.out);
  validate::graphs(cx, j, *p);
  validate::schedule(cx, j, *p);
  validate::evaluation(cx, j, *p);
  // Sized only from a pipeline the passes above accept: a resource's memory function reads its
  // parameters as their contract types them, which a refused value (an int parameter given 1e30)
  // is not, and an estimate of a pipeline that cannot run says nothing useful.
  if (out.empty()) validate::memory(cx, *p);
  if (j.contains("description")) cx.canon["description"] = j["description"];
  if (j.contains("meta")) cx.canon["meta"] = j["meta"];
  p->canonical = cx.canon;
  // The hook for checks beyond the format: the caller's passes (LoadOptions::passes) run on the
  // complete pipeline once the built-in passes found nothing. It is how a layer above the graph
  // adds a check without the graph depending on it: the evaluation protocol lives in the
  // training tools (tools/train/evaluation_pipeline.h), and every marlflow command loads with
  // their train::check_evaluation, which validates the derived evaluation pipeline and reports
  // its problems under /evaluation. Per load rather than process-wide, like load_plugin: the
  // caller states which checks it wants, and nothing global changes what a load reports.
  if (cx.out->empty())
    for (const PipelinePass& pass : options.passes) pass(*p, registry, options, *cx.out);
  return p;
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
      res.diagnostics.push_back(
          Diagnostic{"<--set>", shown(dotted_to_pointer(o.path)),
                     "cannot apply --set " + shown(o.path + "=" + o.value) + ": " + m, "", "", "",
                     "", "", 0, 0});
  }
  res.merged = j;
  if (!res.diagnostics.empty()) return res;
  auto p = validate_pipeline(registry, options, j, file, res.diagnostics);
  if (p && res.diagnostics.empty()) res.pipeline = std::move(p);
  return res;
}

LoadResult load_pipeline_file(const std::string& path, Registry& registry,
                              const LoadOptions& options) {
  LoadResult res;
  std::string text;
  if (std::string why = read_regular_file(path, kMaxPipelineFileBytes, &text); !why.empty()) {
    res.diagnostics.push_back(Diagnostic{
        path, "", "cannot read pipeline file: it " + why,
        "a readable regular file of at most " + std::to_string(kMaxPipelineFileBytes) + " bytes",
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

}  // namespace mf
