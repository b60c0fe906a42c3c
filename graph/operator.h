// Operators are graph nodes. open() allocates every output and workspace; process() reads
// inputs, writes outputs and touches only declared resources, without allocating. Shardable
// operators get process() once per fixed-size row block; finish() then runs serially.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "base/state_dict.h"
#include "base/status.h"
#include "graph/contract.h"
#include "graph/resource.h"
#include "graph/value.h"

namespace mf {

// Where in the schedule a tick is. Identical for every thread count.
struct TickInfo {
  uint64_t seed = 0;
  int64_t episode = 0;  // episode index (0-based)
  int64_t step = 0;     // index of this run of the graph within the episode (0-based)
  int64_t tick = 0;     // global counter of graph runs in this pipeline run
  std::string_view graph;
};

// Rows [begin, end) of dim 0 handled by this call; block = index of the fixed-size row block.
struct RowRange {
  int64_t begin = 0;
  int64_t end = 0;
  int64_t block = 0;
  int64_t size() const { return end - begin; }
};

// Framework-owned wiring of one node; operators use it only through the contexts.
struct NodeBinding {
  std::string node_id;
  std::string graph_name;
  const OperatorContract* contract = nullptr;
  const nlohmann::json* params = nullptr;  // resolved, defaults filled in
  std::vector<const Value*> inputs;        // nullptr for an unconnected optional input
  std::vector<Value>* outputs = nullptr;
  std::vector<Resource*> resources;  // by contract resource index
  SymbolTable symbols;
  std::vector<Shape> static_output_shapes;  // rank 0 when unknown
  std::vector<bool> static_output_known;
  int64_t block_rows = 256;
  int64_t num_blocks = 1;
  int64_t total_rows = 0;
};

class NodeContext {
 public:
  explicit NodeContext(NodeBinding* b, const TickInfo* tick) : b_(b), tick_(tick) {}

  const std::string& node_id() const { return b_->node_id; }
  const std::string& graph_name() const { return b_->graph_name; }
  const std::string& op_name() const { return b_->contract->name; }
  const OperatorContract& contract() const { return *b_->contract; }
  const TickInfo& tick() const { return *tick_; }

  // Inputs. Indices follow the contract's input order; resolve names once in open().
  int num_inputs() const { return static_cast<int>(b_->inputs.size()); }
  int input_index(std::string_view name) const { return b_->contract->input_index(name); }
  bool has_input(int i) const { return b_->inputs[static_cast<size_t>(i)] != nullptr; }
  const Value& in_value(int i) const { return *b_->inputs[static_cast<size_t>(i)]; }
  const Tensor& in(int i) const { return in_value(i).tensor; }
  const Tensor& in(std::string_view name) const { return in(checked_index(input_index(name))); }
  double in_scalar(int i) const { return in_value(i).scalar; }
  const MetricRecord& in_metrics(int i) const { return in_value(i).metrics; }

  // Outputs.
  int num_outputs() const { return static_cast<int>(b_->outputs->size()); }
  int output_index(std::string_view name) const { return b_->contract->output_index(name); }
  Value& out_value(int i) { return (*b_->outputs)[static_cast<size_t>(i)]; }
  Tensor& out(int i) { return out_value(i).tensor; }
  Tensor& out(std::string_view name) { return out(checked_index(output_index(name))); }
  double& out_scalar(int i) { return out_value(i).scalar; }
  MetricRecord& out_metrics(int i) { return out_value(i).metrics; }

  // Parameters (resolved; every declared parameter is present).
  const nlohmann::json& params() const { return *b_->params; }
  int64_t param_int(std::string_view name) const;
  double param_double(std::string_view name) const;
  bool param_bool(std::string_view name) const;
  std::string param_string(std::string_view name) const;
  const nlohmann::json& param_json(std::string_view name) const;
  std::vector<int64_t> param_int_array(std::string_view name) const;
  std::vector<double> param_double_array(std::string_view name) const;

  // Resources by declared slot. Check the type once in open() and keep the pointer.
  Resource* resource_base(std::string_view slot) const;
  template <class T>
  T* resource(std::string_view slot) const {
    return dynamic_cast<T*>(resource_base(slot));
  }

  // Shape symbols bound for this node (from params, resources and connected inputs).
  const SymbolTable& symbols() const { return b_->symbols; }
  int64_t symbol(std::string_view name) const;  // 0 when unbound

  // Row blocking (shardable operators): fixed block size, independent of thread count.
  int64_t block_rows() const { return b_->block_rows; }

 protected:
  static int checked_index(int i) { return i < 0 ? 0 : i; }
  NodeBinding* b_;
  const TickInfo* tick_;
};

class OpenContext : public NodeContext {
 public:
  using NodeContext::NodeContext;
  // The output shape resolved statically from the contract, if every dim is known.
  bool static_output_known(int i) const { return b_->static_output_known[static_cast<size_t>(i)]; }
  const Shape& static_output_shape(int i) const {
    return b_->static_output_shapes[static_cast<size_t>(i)];
  }
  // Resizes output i to its static shape (an error if the shape is not static).
  Status allocate_output(int i);
  // The typed resource for `slot`, or an error naming slot and expected type.
  template <class T>
  Result<T*> require_resource(std::string_view slot) const {
    T* p = resource<T>(slot);
    if (p == nullptr) {
      return Status::error("resource slot '" + std::string(slot) + "' of node '" + node_id() +
                           "' is unbound or of the wrong type");
    }
    return p;
  }
  // The interface T (by T::kInterfaceId, graph/resource.h) of the resource bound to `slot`, for
  // capabilities whose resource type the operator does not know (another plugin's env): works
  // across shared libraries, unlike require_resource's dynamic_cast. The error names slot,
  // node, the bound resource's state and the capability.
  template <class T>
  Result<const T*> require_interface(std::string_view slot) const {
    const Resource* r = resource_base(slot);
    const T* p = interface_cast<T>(r);
    if (p == nullptr) {
      return Status::error("resource slot '" + std::string(slot) + "' of node '" + node_id() +
                           "' is " + (r == nullptr ? "unbound" : "bound to a resource that") +
                           (r == nullptr ? "; expected " : " does not provide ") +
                           describe_capability(T::kInterfaceId));
    }
    return p;
  }
};

class ProcessContext : public NodeContext {
 public:
  ProcessContext(NodeBinding* b, const TickInfo* tick, RowRange rows)
      : NodeContext(b, tick), rows_(rows) {}
  // For a shardable operator the rows of this block; otherwise all rows [0, total_rows).
  const RowRange& rows() const { return rows_; }
  int64_t block_index() const { return rows_.block; }
  int64_t num_blocks() const { return b_->num_blocks; }
  int64_t total_rows() const { return b_->total_rows; }

 private:
  RowRange rows_;
};

class Operator {
 public:
  virtual ~Operator();
  // Allocates every output (tensors to their final shape; metric names) and all workspace.
  // Outputs with a static shape are already allocated (zero) when open() is called.
  virtual Status open(OpenContext& ctx) = 0;
  // One tick (or one row block of a tick). Must not allocate or block.
  virtual Status process(ProcessContext& ctx) = 0;
  // After all blocks of a tick, serially: reductions over blocks in block order.
  virtual Status finish(ProcessContext& ctx);
  virtual Status close();
  virtual Status save_state(StateDict& out) const;
  virtual Status load_state(const StateDict& in);
};

using OperatorFactory = std::function<Result<std::unique_ptr<Operator>>()>;

// A factory that default-constructs Op.
template <class Op>
OperatorFactory operator_factory_of() {
  return []() -> Result<std::unique_ptr<Operator>> {
    return std::unique_ptr<Operator>(std::make_unique<Op>());
  };
}

}  // namespace mf
