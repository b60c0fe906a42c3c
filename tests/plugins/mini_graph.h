// A hand-wired chain of nodes over NodeSlot / ResourceSlot, standing in for an executor in the
// plugin tests: node i reads node i-1's first output (node 0 reads `input`), vectors of n floats.
#pragma once

#include <gtest/gtest.h>

#include <deque>
#include <memory>
#include <string>
#include <vector>

#include "graph/plugin_swap.h"
#include "graph/registry.h"

namespace mf::test {

struct MiniNode {
  NodeBinding binding;
  std::vector<Value> outputs;
  NodeSlot slot;
};

struct MiniResource {
  nlohmann::json params;
  ResourceSlot slot;
};

class MiniGraph {
 public:
  explicit MiniGraph(int64_t n) : n_(n), params_({{"n", n}}) {
    input_.kind = ValueKind::kTensor;
    input_.tensor.resize(DType::kF32, Shape{n});
  }

  Status add_resource(const Registry& registry, const std::string& name, const std::string& type,
                      nlohmann::json params) {
    auto& r = resources_.emplace_back();
    r.params = std::move(params);
    r.slot.entry = registry.acquire_resource(type);
    if (!r.slot.entry) return Status::error("no resource " + type);
    r.slot.context.name = name;
    r.slot.context.type_key = type;
    r.slot.context.params = &r.params;
    auto made = r.slot.entry->factory(r.slot.context);
    if (!made.ok()) return made.status();
    r.slot.resource = std::move(made).value();
    return r.slot.resource->open(r.slot.context);
  }

  // Appends a node running `op`; `resource` binds its only resource slot (if any).
  Status add_node(const Registry& registry, const std::string& id, const std::string& op,
                  int resource = -1) {
    auto& m = nodes_.emplace_back();
    m.slot.entry = registry.acquire_operator(op);
    if (!m.slot.entry) return Status::error("no operator " + op);
    NodeBinding& b = m.binding;
    b.node_id = id;
    b.graph_name = "step";
    b.contract = &m.slot.entry->contract;
    b.params = &params_;
    b.inputs = {nodes_.size() == 1 ? &input_ : &nodes_[nodes_.size() - 2].outputs[0]};
    m.outputs.resize(b.contract->outputs.size());
    for (Value& v : m.outputs) v.kind = ValueKind::kTensor;
    b.outputs = &m.outputs;
    if (resource >= 0)
      b.resources = {resources_[static_cast<size_t>(resource)].slot.resource.get()};
    MF_RETURN_IF_ERROR(b.symbols.bind("N", n_));
    b.static_output_shapes = {Shape{n_}};
    b.static_output_known = {true};
    b.total_rows = n_;
    auto made = m.slot.entry->factory();
    if (!made.ok()) return made.status();
    m.slot.op = std::move(made).value();
    m.slot.binding = &b;
    OpenContext ctx(&b, &tick_);
    return open_operator(*m.slot.op, ctx);
  }

  // One tick over x = [1, 2, ..., n]; returns the last node's output.
  Result<std::vector<float>> run() {
    for (int64_t i = 0; i < n_; ++i) input_.tensor.f32()[i] = static_cast<float>(i + 1);
    for (MiniNode& m : nodes_) {
      ProcessContext ctx(&m.binding, &tick_, RowRange{0, n_, 0});
      MF_RETURN_IF_ERROR(m.slot.op->process(ctx));
      MF_RETURN_IF_ERROR(m.slot.op->finish(ctx));
    }
    ++tick_.tick;
    const Tensor& y = nodes_.back().outputs[0].tensor;
    return std::vector<float>(y.f32(), y.f32() + y.numel());
  }

  SwapTarget target() {
    SwapTarget t;
    for (MiniNode& m : nodes_) t.nodes.push_back(&m.slot);
    for (MiniResource& r : resources_) t.resources.push_back(&r.slot);
    return t;
  }

  MiniNode& node(size_t i) { return nodes_[i]; }
  MiniResource& resource(size_t i) { return resources_[i]; }
  const TickInfo& tick() const { return tick_; }
  // Drops every instance and entry (the graph is destroyed).
  void clear() {
    nodes_.clear();
    resources_.clear();
  }

 private:
  int64_t n_;
  nlohmann::json params_;
  Value input_;
  TickInfo tick_;
  std::deque<MiniNode> nodes_;  // stable addresses
  std::deque<MiniResource> resources_;
};

}  // namespace mf::test
