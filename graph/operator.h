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
#include "graph/contract_builder.h"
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

// What process() and open() share: inputs and outputs by port handle (or bare index), resources,
// symbols, tick. Access by handle is an index into the binding, so it costs nothing per tick.
class NodeContext {
 public:
  explicit NodeContext(NodeBinding* b, const TickInfo* tick) : b_(b), tick_(tick) {}

  const std::string& node_id() const { return b_->node_id; }
  const std::string& graph_name() const { return b_->graph_name; }
  const std::string& op_name() const { return b_->contract->name; }
  const OperatorContract& contract() const { return *b_->contract; }
  const TickInfo& tick() const { return *tick_; }

  // Inputs by handle (the contract's input at the handle's index) or by index.
  int num_inputs() const { return static_cast<int>(b_->inputs.size()); }
  bool has_input(int i) const { return b_->inputs[static_cast<size_t>(i)] != nullptr; }
  bool has_input(const In& p) const { return has_input(p.index); }
  const Value& in_value(int i) const { return *b_->inputs[static_cast<size_t>(i)]; }
  const Value& in_value(const In& p) const { return in_value(p.index); }
  const Tensor& in(int i) const { return in_value(i).tensor; }
  const Tensor& in(const In& p) const { return in(p.index); }
  double in_scalar(int i) const { return in_value(i).scalar; }
  double in_scalar(const In& p) const { return in_scalar(p.index); }
  const MetricRecord& in_metrics(int i) const { return in_value(i).metrics; }
  const MetricRecord& in_metrics(const In& p) const { return in_metrics(p.index); }

  // Outputs likewise.
  int num_outputs() const { return static_cast<int>(b_->outputs->size()); }
  Value& out_value(int i) { return (*b_->outputs)[static_cast<size_t>(i)]; }
  Value& out_value(const Out& p) { return out_value(p.index); }
  Tensor& out(int i) { return out_value(i).tensor; }
  Tensor& out(const Out& p) { return out(p.index); }
  double& out_scalar(int i) { return out_value(i).scalar; }
  double& out_scalar(const Out& p) { return out_scalar(p.index); }
  MetricRecord& out_metrics(int i) { return out_value(i).metrics; }
  MetricRecord& out_metrics(const Out& p) { return out_metrics(p.index); }

  // The resolved parameters (defaults filled in); read them by declaration in open().
  const nlohmann::json& params() const { return *b_->params; }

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
  NodeBinding* b_;
  const TickInfo* tick_;
};

// open(): everything of NodeContext, plus parameters and names. A name or declaration the
// contract lacks (a port, a parameter, a handle at the wrong index, a parameter read as another
// kind) is recorded and fails open() with a message naming node, operator, the name and the
// valid ones; the reader returns a harmless value meanwhile (0, "", an empty tensor).
class OpenContext : public NodeContext {
 public:
  using NodeContext::has_input;
  using NodeContext::in;
  using NodeContext::in_metrics;
  using NodeContext::in_scalar;
  using NodeContext::in_value;
  using NodeContext::NodeContext;
  using NodeContext::out;
  using NodeContext::out_metrics;
  using NodeContext::out_scalar;
  using NodeContext::out_value;

  // Ports by handle, checked against the contract (index and name).
  bool has_input(const In& p) const;
  const Value& in_value(const In& p) const;
  const Tensor& in(const In& p) const { return in_value(p).tensor; }
  double in_scalar(const In& p) const { return in_value(p).scalar; }
  const MetricRecord& in_metrics(const In& p) const { return in_value(p).metrics; }
  Value& out_value(const Out& p);
  Tensor& out(const Out& p) { return out_value(p).tensor; }
  double& out_scalar(const Out& p) { return out_value(p).scalar; }
  MetricRecord& out_metrics(const Out& p) { return out_value(p).metrics; }

  // Ports by name.
  const Tensor& in(std::string_view name) const;
  Tensor& out(std::string_view name);

  // Parameters by declaration: the declared name, read as the declared kind.
  int64_t param(const Param<int64_t>& p) const;
  double param(const Param<double>& p) const;
  bool param(const Param<bool>& p) const;
  std::string param(const Param<std::string>& p) const;
  std::vector<int64_t> param(const Param<std::vector<int64_t>>& p) const;
  std::vector<double> param(const Param<std::vector<double>>& p) const;
  const nlohmann::json& param(const Param<nlohmann::json>& p) const;

  // Parameters by name (param_double also reads an int parameter).
  int64_t param_int(std::string_view name) const;
  double param_double(std::string_view name) const;
  bool param_bool(std::string_view name) const;
  std::string param_string(std::string_view name) const;
  const nlohmann::json& param_json(std::string_view name) const;
  std::vector<int64_t> param_int_array(std::string_view name) const;
  std::vector<double> param_double_array(std::string_view name) const;

  // The first name or declaration that did not resolve (ok when all did).
  const Status& lookup_status() const { return lookup_error_; }

  // The output shape resolved statically from the contract, if every dim is known.
  bool static_output_known(int i) const { return b_->static_output_known[static_cast<size_t>(i)]; }
  bool static_output_known(const Out& p) const { return static_output_known(p.index); }
  const Shape& static_output_shape(int i) const {
    return b_->static_output_shapes[static_cast<size_t>(i)];
  }
  const Shape& static_output_shape(const Out& p) const { return static_output_shape(p.index); }
  // Resizes output i to its static shape (an error if the shape is not static).
  Status allocate_output(int i);
  Status allocate_output(const Out& p) { return allocate_output(p.index); }
  // The typed resource for `slot`, or an error naming the slot (and the declared ones when the
  // contract has no such slot) and the expected type.
  template <class T>
  Result<T*> require_resource(std::string_view slot) const {
    if (b_->contract->find_resource(slot) == nullptr) return unknown_slot(slot);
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
  template <class T>
  Result<T*> require_resource(const Uses& use) const {
    return require_resource<T>(use.slot);
  }
  // Points `out` at the typed resource of the declared slot (the same errors).
  template <class T>
  Status require_resource(const Uses& use, T*& out) const {
    Result<T*> r = require_resource<T>(use.slot);
    if (!r.ok()) return r.status();
    out = r.value();
    return Status();
  }

 private:
  // Records the first lookup failure; later ones would only repeat its consequences.
  void fail(std::string message) const;
  Status unknown_slot(std::string_view slot) const;
  // The declared parameter `name` (recording an error when absent or not of `kind`).
  const nlohmann::json* find_param(std::string_view name, ParamKind kind, bool numeric_ok) const;
  mutable Status lookup_error_;
  Value scratch_;  // what an unresolved port reads and writes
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

// Calls op.open(ctx); a name or declaration that did not resolve during open() is the error
// (it is the cause of whatever else open() reported). Every framework call of open() uses this.
Status open_operator(Operator& op, OpenContext& ctx);

using OperatorFactory = std::function<Result<std::unique_ptr<Operator>>()>;

// A factory that default-constructs Op.
template <class Op>
OperatorFactory operator_factory_of() {
  return []() -> Result<std::unique_ptr<Operator>> {
    return std::unique_ptr<Operator>(std::make_unique<Op>());
  };
}

}  // namespace mf
