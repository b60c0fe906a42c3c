// "extends": reading a pipeline's base files and merging a derived file over its base.
//
// Objects deep-merge and arrays replace, except the node lists of "graphs", which merge by node
// id (docs/schema.md, section Extends): a derived file states only how its graphs differ.
#include "graph/pipeline_extends.h"

#include <algorithm>
#include <filesystem>
#include <map>

#include "graph/json_util.h"
#include "graph/pipeline.h"

namespace mf {

using nlohmann::json;
namespace fs = std::filesystem;

void deep_merge(json& base, const json& patch) {
  if (!base.is_object() || !patch.is_object()) {
    base = patch;
    return;
  }
  for (auto it = patch.begin(); it != patch.end(); ++it) {
    if (base.contains(it.key()) && base[it.key()].is_object() && it.value().is_object())
      deep_merge(base[it.key()], it.value());
    else
      base[it.key()] = it.value();
  }
}

namespace {

// RFC 7386 merge patch: objects merge recursively, a null value deletes the key, anything else
// replaces. Used for node overrides, where deleting one input or parameter must be expressible.
void merge_patch(json& target, const json& patch) {
  if (!patch.is_object()) {
    target = patch;
    return;
  }
  if (!target.is_object()) target = json::object();
  for (auto it = patch.begin(); it != patch.end(); ++it) {
    if (it.value().is_null())
      target.erase(it.key());
    else
      merge_patch(target[it.key()], it.value());
  }
}

Diagnostic node_diagnostic(const std::string& file, const std::string& pointer, std::string message,
                           std::string expected, std::string found, std::string node = "") {
  Diagnostic d =
      Diagnostic::at(file, pointer, std::move(message), std::move(expected), std::move(found));
  d.node = std::move(node);
  return d;
}

// Merges the node list `derived` of graph `graph` in `file` over the base's list `base` (empty
// when the base has no such graph). Base nodes keep their order (it can matter to scheduling);
// added nodes follow them in the derived file's order. Returns false when a problem was reported.
bool merge_node_list(json& base, const json& derived, const std::string& graph, bool base_has_graph,
                     const std::string& file, const std::string& base_file, Diagnostics& out) {
  std::vector<std::string> base_ids;
  std::map<std::string, size_t> base_index;
  for (size_t i = 0; i < base.size(); ++i) {
    const json& n = base[i];
    if (n.is_object() && n.contains("id") && n["id"].is_string()) {
      base_ids.push_back(n["id"].get<std::string>());
      base_index.emplace(base_ids.back(), i);
    }
  }
  const std::string list_ptr = pointer_join("/graphs", graph);
  const std::string base_nodes =
      base_has_graph ? "one of the ids of graph '" + graph + "' in " + base_file + ": " +
                           (base_ids.empty() ? std::string("none") : join_names(base_ids))
                     : "nothing: " + base_file + " has no graph '" + graph + "'";
  std::vector<bool> removed(base.size(), false);
  std::vector<std::string> seen;
  json added = json::array();
  bool ok = true;
  for (size_t i = 0; i < derived.size(); ++i) {
    const json& n = derived[i];
    const std::string ptr = pointer_join(list_ptr, i);
    if (!n.is_object() || !n.contains("id") || !n["id"].is_string()) {
      out.push_back(node_diagnostic(
          file, ptr,
          "a node of a file that extends another needs a string 'id' (nodes merge by id)",
          "a node object with a string \"id\"", n.dump()));
      ok = false;
      continue;
    }
    const std::string id = n["id"].get<std::string>();
    const std::string id_ptr = pointer_join(ptr, "id");
    if (std::find(seen.begin(), seen.end(), id) != seen.end()) {
      out.push_back(node_diagnostic(file, id_ptr,
                                    "appears twice in this file's graph '" + graph + "'",
                                    "each id once per graph", "'" + id + "' again", id));
      ok = false;
      continue;
    }
    seen.push_back(id);
    auto in_base = base_index.find(id);
    if (n.contains(kRemoveNodeKey)) {
      const std::string marker_ptr = pointer_join(ptr, kRemoveNodeKey);
      if (n[kRemoveNodeKey] != true || n.size() != 2) {
        out.push_back(node_diagnostic(
            file, marker_ptr,
            "a remove marker is exactly {\"id\": \"" + id + "\", \"" + kRemoveNodeKey + "\": true}",
            "only \"id\" and \"" + std::string(kRemoveNodeKey) + "\": true", n.dump(), id));
        ok = false;
      } else if (in_base == base_index.end()) {
        out.push_back(node_diagnostic(file, id_ptr,
                                      "cannot remove it: the base has no node with this id",
                                      base_nodes, "'" + id + "'", id));
        ok = false;
      } else {
        removed[in_base->second] = true;
      }
    } else if (in_base != base_index.end()) {
      merge_patch(base[in_base->second], n);
    } else if (n.contains("op")) {
      added.push_back(n);
    } else {
      out.push_back(node_diagnostic(
          file, id_ptr,
          "an override (a node without 'op') of a node the base does not have (give an 'op' "
          "to add a node)",
          base_nodes, "'" + id + "'", id));
      ok = false;
    }
  }
  json merged = json::array();
  for (size_t i = 0; i < base.size(); ++i)
    if (!removed[i]) merged.push_back(std::move(base[i]));
  for (auto& n : added) merged.push_back(std::move(n));
  base = std::move(merged);
  return ok;
}

bool resolve_extends_chain(json& j, const std::string& file, const std::string& dir,
                           Diagnostics& out, std::vector<std::string>& chain) {
  if (!j.is_object() || !j.contains("extends")) return true;
  json ext = j["extends"];
  j.erase("extends");
  if (!ext.is_string()) {
    out.push_back(Diagnostic{file, "/extends", "'extends' must be a file name", "string",
                             ext.dump(), "", "", "", 0, 0});
    return false;
  }
  fs::path base_path = fs::path(dir) / ext.get<std::string>();
  std::string base_file = base_path.lexically_normal().string();
  if (std::find(chain.begin(), chain.end(), base_file) != chain.end()) {
    out.push_back(
        Diagnostic{file, "/extends",
                   "'extends' forms a cycle: " + join_names(chain, " -> ") + " -> " + base_file, "",
                   "", "", "", "", 0, 0});
    return false;
  }
  std::string text;
  if (std::string why = read_regular_file(base_file, kMaxPipelineFileBytes, &text); !why.empty()) {
    out.push_back(Diagnostic{
        file, "/extends", "cannot read base pipeline '" + base_file + "': it " + why,
        "a readable regular file of at most " + std::to_string(kMaxPipelineFileBytes) + " bytes",
        "'" + ext.get<std::string>() + "'", "", "", "", 0, 0});
    return false;
  }
  auto base = parse_json_text(text, base_file, out);
  if (!base) return false;
  // A base that is not an object would replace the derived file's content or be dropped by the
  // merge, silently.
  if (!base->is_object()) {
    out.push_back(Diagnostic{file, "/extends",
                             "base pipeline '" + base_file + "' is not a JSON object", "object",
                             std::string(base->type_name()), "", "", "", 0, 0});
    return false;
  }
  chain.push_back(base_file);
  if (!resolve_extends_chain(*base, base_file, base_path.parent_path().string(), out, chain))
    return false;
  bool ok = merge_extends(*base, j, file, base_file, out);
  j = std::move(*base);
  return ok;
}

}  // namespace

bool merge_extends(json& base, const json& derived, const std::string& file,
                   const std::string& base_file, Diagnostics& out) {
  if (!base.is_object() || !derived.is_object()) {
    base = derived;
    return true;
  }
  bool ok = true;
  for (auto it = derived.begin(); it != derived.end(); ++it) {
    if (it.key() != "graphs" || !it.value().is_object()) {
      deep_merge(base[it.key()], it.value());
      continue;
    }
    json& graphs = base["graphs"];
    if (!graphs.is_object()) graphs = json::object();
    for (auto g = it.value().begin(); g != it.value().end(); ++g) {
      if (!g.value().is_array()) {  // not a node list: replaced, and validation reports it
        graphs[g.key()] = g.value();
        continue;
      }
      json& nodes = graphs[g.key()];
      bool base_has_graph = nodes.is_array();
      if (!base_has_graph) nodes = json::array();
      ok = merge_node_list(nodes, g.value(), g.key(), base_has_graph, file, base_file, out) && ok;
    }
  }
  return ok;
}

bool resolve_extends(json& j, const std::string& file, const std::string& dir, Diagnostics& out) {
  std::vector<std::string> chain;
  if (!file.empty()) chain.push_back(fs::path(file).lexically_normal().string());
  return resolve_extends_chain(j, file, dir, out, chain);
}

}  // namespace mf
