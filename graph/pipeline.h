// Pipeline: the parsed, merged (extends), overridden (--set/--seed/--threads) and fully validated
// form of a pipeline JSON file. Validation reports every problem at once as Diagnostics; nothing
// is created or run until a pipeline validates.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "graph/contract.h"
#include "graph/diagnostic.h"
#include "graph/registry.h"
#include "graph/value.h"

namespace mf {

inline constexpr int kSchemaVersion = 1;
inline constexpr int64_t kDefaultBlockRows = 256;
inline constexpr int kDefaultThreads = 2;

struct InputSource {
  int node = -1;         // index in the graph's nodes; -1 = unconnected optional input
  int port = -1;         // output index of that node
  bool delayed = false;  // reads the value of the previous tick of the same graph (zeros first)
};

struct NodeSpec {
  std::string id;
  std::string op;
  std::string pointer;  // "/graphs/<g>/<i>"
  std::shared_ptr<const OperatorEntry> entry;
  nlohmann::json params;            // resolved, every declared parameter present
  std::vector<InputSource> inputs;  // by contract input index
  std::vector<int> resources;       // by contract resource index: pipeline resource index
  SymbolTable symbols;
  std::vector<Shape> out_shapes;  // static output shapes (when known)
  std::vector<bool> out_known;
  const OperatorContract& contract() const { return entry->contract; }
};

struct GraphSpec {
  std::string name;
  std::vector<NodeSpec> nodes;
  std::vector<int> topo;                // node indices, dependencies first (delayed edges ignored)
  std::vector<std::vector<int>> preds;  // non-delayed predecessors (unique)
  int64_t block_rows = kDefaultBlockRows;
  int node_index(const std::string& id) const;
};

struct ResourceSpec {
  std::string name;
  std::string type;
  std::string pointer;
  nlohmann::json params;  // resolved
  std::shared_ptr<const ResourceEntry> entry;
};

struct ScheduleEntry {
  int graph = -1;
  int64_t repeat = 1;
};

struct EveryEntry {
  int64_t episodes = 1;  // runs after every K-th episode (episode index + 1 divisible by K)
  std::vector<ScheduleEntry> run;
};

// The pipeline's "schedule" section (which graphs run per episode). Not mf::Schedule
// (base/schedule.h), the scheduled value of training progress.
struct PipelineSchedule {
  int64_t episodes = 1;
  std::vector<ScheduleEntry> episode;
  std::vector<EveryEntry> every;
};

// The "evaluation" section (docs/schema.md), parsed as part of the pipeline format: how the
// evaluation pipeline of the protocol in ../shared/spec/metrics.md is derived from this pipeline.
// The derivation is a training concern (train::load_evaluation_pipeline,
// tools/train/evaluation_pipeline.h).
struct EvaluationSpec {
  bool present = false;            // the pipeline has an "evaluation" section
  int64_t episodes = 100;          // single-env evaluation episodes
  int64_t max_envs = 100;          // envs of the evaluation pipeline = min(episodes, max_envs)
  std::vector<std::string> carry;  // resources whose state is copied from the trained runtime
  std::vector<std::pair<std::string, nlohmann::json>> sets;  // dotted path -> value, key order
  std::string envs;         // dotted path of the env count ("" = left as it is)
  nlohmann::json schedule;  // replacement {"episode": [...]}; null = the pipeline's
  std::string log;          // the reporter resource ("" = the only one)
};

struct Pipeline {
  std::string name;
  std::string file;  // path as given ("" for in-memory)
  std::string dir;   // directory of the file
  uint64_t seed = 0;
  int threads = kDefaultThreads;
  int64_t block_rows = kDefaultBlockRows;
  std::vector<std::string> plugins;
  std::vector<ResourceSpec> resources;
  std::vector<GraphSpec> graphs;
  PipelineSchedule schedule;
  EvaluationSpec evaluation;
  nlohmann::json canonical;  // the pipeline with every default filled in

  int graph_index(const std::string& name) const;
  int resource_index(const std::string& name) const;
};

// A "path=value" override; the value is parsed as JSON, else taken as a string.
// A part that is not a number, met on an array of objects with "id", selects the element with that
// id: "graphs.step.act.params.greedy" (an unknown id names the ids present).
struct Override {
  std::string path;  // dotted, array indices as numbers: "resources.env.params.agents"
  std::string value;
};

struct LoadOptions;

// A validation pass the caller of a load adds (LoadOptions::passes): it sees the whole validated
// pipeline and appends its problems to `out` (with the pipeline's file and JSON pointers).
using PipelinePass = std::function<void(const Pipeline& pipeline, Registry& registry,
                                        const LoadOptions& options, Diagnostics& out)>;

struct LoadOptions {
  std::optional<uint64_t> seed;
  std::optional<int> threads;
  std::vector<Override> sets;
  // Bytes the pipeline may need (validation's estimate, graph/validate/memory.cc); a pipeline
  // estimated above it is refused before anything is allocated. Unset: no limit (the marlflow
  // commands set the machine's available memory, or --max-memory).
  std::optional<int64_t> max_memory;
  // Called for each name in "plugins" before operators are looked up (the plugin loader's call
  // point). Unset: any listed plugin is reported as not loadable.
  std::function<Status(const std::string& name, Registry& registry)> load_plugin;
  // Checks beyond the pipeline format, run in order once the built-in passes found no problem
  // (e.g. train::check_evaluation, which validates the derived evaluation pipeline; every
  // marlflow command that loads a pipeline adds it). A pass's problems fail the load.
  std::vector<PipelinePass> passes;
};

struct LoadResult {
  std::shared_ptr<const Pipeline> pipeline;  // set only when there are no diagnostics
  Diagnostics diagnostics;
  nlohmann::json merged;  // the JSON after extends and overrides (for tools)
  bool ok() const { return pipeline != nullptr && diagnostics.empty(); }
};

// The memory a pipeline needs once its runtime opens, as validation estimates it (graph/validate/
// memory.cc): every graph output (with the copies delayed inputs keep) and what each resource
// contract's `memory` reports (env state, rollout and replay buffers). Networks and operator
// workspaces are not counted yet. Bytes saturate at INT64_MAX.
struct MemoryItem {
  int64_t bytes = 0;
  std::string what;     // "graph 'step' node 'obs' output 'obs' [8, 3, 18] (E = 8, N = 3)"
  std::string pointer;  // the node's or the resource's JSON pointer: where to lower it
  std::string node;     // the node's id ("" for a resource)
};
struct MemoryEstimate {
  int64_t total = 0;
  int64_t saved = 0;  // what the resources' save_state copies (MemoryPart::saved, summed)
  std::vector<MemoryItem> items;        // largest first
  std::string largest(size_t k) const;  // the k largest, "what: 1.5 GiB; ..."
};
// kTrain: everything, and the state a checkpoint copies (MemoryPart::saved: held once while a
// checkpoint is written or read; the file is streamed to and from it). kEvaluate: an evaluation
// runtime, which only acts and never checkpoints, so neither that nor the parts allocated at their
// first write (MemoryPart::on_first_write: a replay).
enum class MemoryUse { kTrain, kEvaluate };
MemoryEstimate estimate_memory(const Pipeline& pipeline, MemoryUse use = MemoryUse::kTrain);
std::string bytes_text(int64_t bytes);  // "7.3 TiB"

// Reads a file (following "extends"), applies overrides, validates.
LoadResult load_pipeline_file(const std::string& path, Registry& registry,
                              const LoadOptions& options = {});
// Validates in-memory JSON ("extends" resolved relative to `dir`).
LoadResult load_pipeline_json(const nlohmann::json& j, Registry& registry,
                              const LoadOptions& options = {}, const std::string& file = "",
                              const std::string& dir = ".");

// Parses "a.b=value" (for --set); false on a missing '='.
bool parse_override(const std::string& text, Override* out);
// Applies one override to `j`; "" on success, else the problem.
std::string apply_override(nlohmann::json& j, const Override& o);
// Sets `value` at a dotted path (as an override: node ids select array elements); `resolved`
// receives the JSON pointer it landed on. "" on success, else the problem.
std::string apply_path(nlohmann::json& j, const std::string& path, const nlohmann::json& value,
                       std::string* resolved = nullptr);
// The value at a dotted path (node ids allowed in arrays of objects), or nullptr.
const nlohmann::json* find_path(const nlohmann::json& j, const std::string& path);
// Deep merge: objects merge recursively, everything else (arrays included) is replaced.
void deep_merge(nlohmann::json& base, const nlohmann::json& patch);

// Reads JSON text, reporting malformed JSON (line, column) and duplicate keys as diagnostics.
std::optional<nlohmann::json> parse_json_text(const std::string& text, const std::string& file,
                                              Diagnostics& out);

// The JSON Schema (draft 2020-12) of the pipeline format.
nlohmann::json pipeline_json_schema();

}  // namespace mf
