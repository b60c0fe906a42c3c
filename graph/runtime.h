// Runtime: a validated pipeline made live. Creates and opens the resources (dependencies
// first), builds every graph once (operators opened, outputs preallocated, one executor per
// graph) and runs ticks or the whole schedule.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "base/state_dict.h"
#include "base/status.h"
#include "graph/collective.h"
#include "graph/executor.h"
#include "graph/pipeline.h"
#include "graph/plugin_swap.h"
#include "graph/resource.h"
#include "graph/trace.h"

namespace mf {

enum class ExecutorKind { kTbb, kSerial };

struct RuntimeOptions {
  std::optional<int> threads;  // overrides the pipeline's threads
  ExecutorKind executor = ExecutorKind::kTbb;
  bool trace = false;              // record a Chrome trace
  size_t trace_reserve = 1 << 16;  // events reserved per thread slot
  // The ranks of a data-parallel job this process is one of (null: a single process); the
  // runtime keeps it alive and hands it to every resource (ResourceContext::collective).
  std::shared_ptr<Collective> collective;
};

class Runtime {
 public:
  static Result<std::unique_ptr<Runtime>> create(std::shared_ptr<const Pipeline> pipeline,
                                                 const RuntimeOptions& options = {});
  ~Runtime();
  Runtime(const Runtime&) = delete;
  Runtime& operator=(const Runtime&) = delete;

  const Pipeline& pipeline() const { return *pipeline_; }
  int threads() const { return threads_; }

  // One tick of graph g. `step` is the index of this run within the episode.
  Status run_graph(int g, int64_t episode, int64_t step);
  Status run_graph(const std::string& name, int64_t episode = 0, int64_t step = 0);
  // Runs `n` ticks of graph g in episode `episode`, steps 0..n-1.
  Status run_ticks(const std::string& name, int64_t n, int64_t episode = 0);
  // The whole schedule. `after_episode(e)` runs after episode e (and its every-K graphs);
  // returning an error stops the run.
  Status run_schedule(const std::function<Status(int64_t episode)>& after_episode = {});
  // Schedule episode `episode` alone: its "episode" entries, then the "every" entries due after
  // it ((episode + 1) % K == 0). run_schedule is this for episodes 0..episodes-1.
  // `after_tick(g, step)`, when set, runs after every tick (e.g. to record outputs per step).
  using TickHook = std::function<Status(int graph, int64_t step)>;
  Status run_episode(int64_t episode, const TickHook& after_tick = {});
  int64_t ticks() const { return tick_; }
  // Restores the global tick counter (TickInfo::tick) when resuming from a checkpoint.
  void set_ticks(int64_t ticks) { tick_ = ticks; }

  Resource* resource(const std::string& name) const;
  // Tap: the current value of an output port (valid for the runtime's life).
  const Value* output(const std::string& graph, const std::string& node,
                      const std::string& port) const;
  GraphInstance& graph(int g) { return *graphs_[static_cast<size_t>(g)]; }
  const GraphInstance& graph(int g) const { return *graphs_[static_cast<size_t>(g)]; }

  // State of every resource and every stateful operator ("resources.<name>.*",
  // "nodes.<graph>.<id>.*").
  Status save_state(StateDict& out) const;
  Status load_state(const StateDict& in);

  // Hot swap at a tick boundary (between run_graph calls, never during one). `swap` receives
  // every live node and resource slot of this runtime; whatever it leaves in a slot (the old
  // instance, or its replacement) runs from the next tick on. Use it with
  // PluginLoader::hot_swap (another plugin, or a rebuilt library at a new path) or swap_nodes.
  using SwapFn = std::function<Result<SwapReport>(SwapTarget&, const TickInfo&)>;
  Result<SwapReport> swap_with(const SwapFn& swap);
  // Renames operators and resources by `map` and takes the new entries from `registry`; state
  // is handed over through save_state/load_state, nodes bound to a replaced resource are
  // re-opened against it, and on any error the old instances keep running.
  Result<SwapReport> hot_swap(const NameMap& map, const Registry& registry);

  // Per-node table: graph, node, op, calls, total ms, mean us.
  void print_stats(std::ostream& os) const;
  nlohmann::json stats_json() const;
  void clear_stats();
  const TraceRecorder* trace() const { return trace_.get(); }
  nlohmann::json trace_json() const;
  Status write_trace(const std::string& path) const;

 private:
  Runtime() = default;
  // Points every dependency of `ctx` at the live instance of the resource it names (nullptr
  // when that resource is not open).
  void bind_dependencies(ResourceContext& ctx) const;
  std::shared_ptr<const Pipeline> pipeline_;
  int threads_ = 1;
  std::shared_ptr<Collective> collective_;  // outlives the resources' channels
  std::vector<std::unique_ptr<Resource>> resources_;
  std::vector<ResourceContext> resource_contexts_;  // what each resource was opened with
  std::vector<std::shared_ptr<const ResourceEntry>> resource_entries_;  // live entries
  std::vector<bool> resource_open_;
  std::vector<int> open_order_;  // resource indices in the order they were opened
  std::vector<std::unique_ptr<GraphInstance>> graphs_;
  std::shared_ptr<TbbArena> arena_;
  std::vector<std::unique_ptr<Executor>> executors_;
  std::unique_ptr<TraceRecorder> trace_;
  int64_t tick_ = 0;
};

}  // namespace mf
