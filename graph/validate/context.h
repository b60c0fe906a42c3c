// What the passes of pipeline validation share (graph/validate/*.cc, called in order by
// validate_pipeline in graph/pipeline.cc): the diagnostics sink, the canonical JSON being built,
// and the small JSON helpers every pass uses. Internal to mf_graph.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "graph/contract.h"
#include "graph/diagnostic.h"
#include "graph/pipeline.h"
#include "graph/registry.h"

namespace mf::validate {

using nlohmann::json;

struct Context {
  Registry& registry;
  const LoadOptions& options;
  std::string file;  // the pipeline file every diagnostic names
  Diagnostics* out;
  json canon = json::object();          // the pipeline with every default filled in, so far
  json resolved_root = json::object();  // resolved resources (+ meta): what dotted refs read

  void add(std::string pointer, std::string message, std::string expected = "",
           std::string found = "", std::string node = "", std::string port = "",
           std::string param = "");
};

// "int 3", "string \"x\"" (shortened): the `found` text of a diagnostic.
std::string found_value(const json& v);
// Reports every key of `obj` not in `allowed` (with the nearest allowed names).
void check_keys(Context& cx, const json& obj, const std::string& ptr,
                const std::vector<std::string>& allowed, const std::string& node = "");
// Resolves parameters against specs: unknown, missing, wrong, out of range; fills defaults.
json resolve_params(Context& cx, const json* given, const std::vector<ParamSpec>& specs,
                    const std::string& ptr, const std::string& node, const std::string& owner);
// obj[key] when obj is an object that has it, else nullptr.
const json* get(const json& obj, const char* key);
// Looks up a dotted reference ("resources.env.params.max_cycles" or "env.max_cycles").
std::optional<int64_t> resolve_ref(const json& root, const std::string& ref);

// Dotted paths (defined with the overrides in graph/pipeline.cc; setting and finding a value at
// one: apply_path, find_path in graph/pipeline.h).
std::vector<std::string> split_dots(const std::string& path);
bool is_index(const std::string& s);
// The value of an index part ("12"); nullopt when `s` is not an index or does not fit in size_t
// (no index that large can be in range, and std::stoul would throw).
std::optional<size_t> index_value(const std::string& s);

// ---- the passes, in the order validate_pipeline runs them ----------------------------------
// top_level.cc: the top-level keys and settings (name, schema, seed, threads, block_rows).
void top_level(Context& cx, const json& j, Pipeline& p);
// top_level.cc: the "plugins" list (names into p.plugins and the canonical form); returns the
// entries to load.
std::vector<std::pair<std::string, const json*>> plugin_list(Context& cx, const json& j,
                                                             Pipeline& p);
// plugins.cc: loads each listed plugin into the registry (the one step of the load that changes
// the registry; it runs before any operator or resource type is looked up).
void load_plugins(Context& cx, const std::vector<std::pair<std::string, const json*>>& entries);
// nodes.cc: the resources section (types, parameters).
void resources(Context& cx, const json& j, Pipeline& p);
// nodes.cc: graphs and graph_options: each graph's nodes (ids, operators, params, uses, inputs),
// then its edges, order, shapes and races.
void graphs(Context& cx, const json& j, Pipeline& p);

// An input binding read from a node, resolved against its source once every node is known.
struct PendingEdge {
  int node;
  int port_in;
  std::string src_node;
  std::string src_port;
  bool delayed;
  std::string ptr;
};
// edges.cc: resolves the edges of `g` (sources, ports, types) and reports unconnected inputs.
void resolve_edges(Context& cx, GraphSpec& g, const std::vector<PendingEdge>& edges,
                   const std::vector<std::string>& ids);
// edges.cc: predecessors, cycles, topological order; then shapes and races of an acyclic graph.
void order_and_check(Context& cx, Pipeline& p, GraphSpec& g, const std::string& gptr);
// edges.cc: static shapes along the topological order (binders, unification, delayed inputs).
void shapes(Context& cx, Pipeline& p, GraphSpec& g);
// races.cc: resource races (two nodes touching a resource, one writing, with no path between).
void races(Context& cx, Pipeline& p, GraphSpec& g, const std::vector<std::vector<int>>& succ);
// top_level.cc: the schedule (episode list, every-K entries, dotted repeat references).
void schedule(Context& cx, const json& j, Pipeline& p);
// memory.cc: the estimate of the memory the graphs' tensors need (every statically shaped
// output, and each copy a delayed input keeps) against LoadOptions::max_memory, before anything
// is allocated; over it, one problem naming the largest outputs and the symbols that size them.
void memory(Context& cx, const Pipeline& p);
// evaluation.cc: the "evaluation" section's own keys (the derived evaluation pipeline is the
// training tools' pass, train::check_evaluation, which callers add through LoadOptions::passes).
void evaluation(Context& cx, const json& j, Pipeline& p);
// Then the caller's LoadOptions::passes, once the pipeline is clean (validate_pipeline).

}  // namespace mf::validate
