// A built graph (operators opened, outputs preallocated) and the executors that run it:
// SerialExecutor (the reference) and TbbExecutor (a tbb::flow::graph of continue_nodes built once
// inside a task_arena and run many times; shardable operators over fixed-size row blocks).
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "base/status.h"
#include "graph/operator.h"
#include "graph/pipeline.h"
#include "graph/trace.h"
#include "graph/value.h"

namespace mf {

// One graph of a pipeline, instantiated: operators created and opened, every output and
// delay buffer allocated. Owned by a Runtime.
class GraphInstance {
 public:
  GraphInstance(const GraphSpec& spec, int graph_index);
  ~GraphInstance();
  GraphInstance(const GraphInstance&) = delete;
  GraphInstance& operator=(const GraphInstance&) = delete;

  // Creates and opens every operator in topological order.
  Status open(const std::vector<Resource*>& resources, const std::vector<ResourceSpec>& rspecs,
              const TickInfo& open_tick);
  Status close();

  // Runs node n for one tick; `parallel_blocks` spreads a shardable node's blocks over the
  // current task arena. Records stats and, when set, a trace slice.
  Status run_node(int n, const TickInfo& tick, bool parallel_blocks, TraceRecorder* trace);
  // After a tick: copies delayed sources into their buffers (zeros before the first tick).
  void end_tick();
  void reset_delays();

  const GraphSpec& spec() const { return spec_; }
  int graph_index() const { return graph_index_; }
  size_t size() const { return spec_.nodes.size(); }
  Operator* op(int n) { return ops_[static_cast<size_t>(n)].get(); }
  const std::vector<Value>& outputs(int n) const { return outputs_[static_cast<size_t>(n)]; }
  std::vector<Value>& mutable_outputs(int n) { return outputs_[static_cast<size_t>(n)]; }
  const NodeStats& stats(int n) const { return stats_[static_cast<size_t>(n)]; }
  void clear_stats();

  // Hot swap (Runtime::hot_swap): the live parts of node n that a swap may replace. The entry
  // starts as the pipeline's and is replaced together with the operator instance.
  NodeBinding& binding(int n) { return bindings_[static_cast<size_t>(n)]; }
  std::unique_ptr<Operator>& op_slot(int n) { return ops_[static_cast<size_t>(n)]; }
  std::shared_ptr<const OperatorEntry>& entry_slot(int n) {
    return entries_[static_cast<size_t>(n)];
  }

 private:
  const GraphSpec& spec_;
  int graph_index_;
  std::vector<std::unique_ptr<Operator>> ops_;
  std::vector<NodeBinding> bindings_;
  std::vector<std::vector<Value>> outputs_;
  std::vector<std::unique_ptr<Value>> delay_buffers_;
  std::vector<std::pair<const Value*, Value*>> delay_copies_;
  std::vector<NodeStats> stats_;
  std::vector<bool> opened_;
  std::vector<std::shared_ptr<const OperatorEntry>> entries_;  // live entry per node
};

class Executor {
 public:
  virtual ~Executor();
  // Runs every node of the graph once. A failing node cancels the rest of the run; the error
  // names graph, tick, node id and operator.
  virtual Status run(const TickInfo& tick) = 0;
  virtual const char* name() const = 0;
};

std::unique_ptr<Executor> make_serial_executor(GraphInstance& graph, TraceRecorder* trace);

// The arena is shared by every graph of a runtime; threads = its concurrency.
class TbbArena;
std::shared_ptr<TbbArena> make_tbb_arena(int threads);
int tbb_arena_threads(const TbbArena& arena);
std::unique_ptr<Executor> make_tbb_executor(GraphInstance& graph, std::shared_ptr<TbbArena> arena,
                                            TraceRecorder* trace);

}  // namespace mf
