#include "graph/plugin_swap.h"

#include <algorithm>
#include <exception>
#include <map>
#include <utility>

namespace mf {

NameMap prefix_name_map(std::string from_plugin, std::string to_plugin) {
  return [from = std::move(from_plugin) + ".",
          to = std::move(to_plugin) + "."](std::string_view name) -> std::string {
    if (name.size() <= from.size() || name.substr(0, from.size()) != from) return "";
    return to + std::string(name.substr(from.size()));
  };
}

OperatorLookup registry_operator_lookup(const Registry& registry) {
  return [&registry](std::string_view name) { return registry.acquire_operator(name); };
}

ResourceLookup registry_resource_lookup(const Registry& registry) {
  return [&registry](std::string_view name) { return registry.acquire_resource(name); };
}

namespace {

std::string join_dims(const std::vector<std::string>& dims) {
  std::string s = "[";
  for (size_t i = 0; i < dims.size(); ++i) {
    if (i) s += ", ";
    s += dims[i];
  }
  return s + "]";
}

Status check_ports(const char* what, const std::vector<PortSpec>& a,
                   const std::vector<PortSpec>& b) {
  if (a.size() != b.size()) {
    return Status::error(std::string(what) + " ports differ in number (" +
                         std::to_string(a.size()) + " vs " + std::to_string(b.size()) + ")");
  }
  for (size_t i = 0; i < a.size(); ++i) {
    const PortSpec& p = a[i];
    const PortSpec& q = b[i];
    std::string where = std::string(what) + " port " + std::to_string(i) + " '" + p.name + "'";
    if (p.name != q.name) return Status::error(where + " is named '" + q.name + "' in the new one");
    if (p.type_key != q.type_key)
      return Status::error(where + " has type " + p.type_key + " vs " + q.type_key);
    if (p.shape != q.shape)
      return Status::error(where + " has shape " + join_dims(p.shape) + " vs " +
                           join_dims(q.shape));
    if (p.optional != q.optional) return Status::error(where + " differs in optionality");
  }
  return Status();
}

Status check_params(const std::vector<ParamSpec>& specs, const nlohmann::json* params) {
  for (const ParamSpec& spec : specs) {
    const nlohmann::json* v = nullptr;
    if (params != nullptr && params->is_object()) {
      auto it = params->find(spec.name);
      if (it != params->end()) v = &*it;
    }
    if (v == nullptr) {
      return Status::error("parameter '" + spec.name +
                           "' of the new one is not set for this node (parameters cannot be "
                           "added by a swap)");
    }
    std::string m = check_param_value(spec, *v);
    if (!m.empty()) return Status::error("parameter '" + spec.name + "': " + m);
  }
  return Status();
}

}  // namespace

Status check_operator_compatible(const OperatorContract& from, const OperatorContract& to,
                                 const nlohmann::json* params, const NameMap& map) {
  Status s = check_ports("input", from.inputs, to.inputs);
  if (s.ok()) s = check_ports("output", from.outputs, to.outputs);
  if (s.ok() && from.shardable != to.shardable)
    s = Status::error(std::string("shardable is ") + (from.shardable ? "true" : "false") + " vs " +
                      (to.shardable ? "true" : "false"));
  if (s.ok() && from.resources.size() != to.resources.size())
    s = Status::error("resource slots differ in number (" + std::to_string(from.resources.size()) +
                      " vs " + std::to_string(to.resources.size()) + ")");
  for (size_t i = 0; s.ok() && i < from.resources.size(); ++i) {
    const ResourceUse& u = from.resources[i];
    const ResourceUse& w = to.resources[i];
    std::string where = "resource slot '" + u.slot + "'";
    if (u.slot != w.slot) {
      s = Status::error(where + " is named '" + w.slot + "' in the new one");
    } else if (u.access != w.access) {
      s = Status::error(where + " has access " + std::string(access_name(u.access)) + " vs " +
                        std::string(access_name(w.access)));
    } else if (u.type_key != w.type_key && (map ? map(u.type_key) : "") != w.type_key) {
      s = Status::error(where + " has type " + u.type_key + " vs " + w.type_key);
    }
  }
  if (s.ok()) s = check_params(to.params, params);
  return s.with_prefix(s.ok() ? "" : "'" + to.name + "' cannot replace '" + from.name + "'");
}

Status check_resource_compatible(const ResourceContract& from, const ResourceContract& to,
                                 const nlohmann::json* params) {
  const std::string what = "'" + to.type_key + "' cannot replace '" + from.type_key + "'";
  // Dependents of the slot were opened against `from`'s capabilities, and the replacement is
  // opened with the dependencies bound for `from`.
  for (const auto& id : from.provides)
    if (!to.provides_capability(id))
      return Status::error("it does not provide " + describe_capability(id)).with_prefix(what);
  for (const auto& d : to.dependencies) {
    const ResourceDependency* had = from.find_dependency(d.param);
    if (had == nullptr || had->capability != d.capability)
      return Status::error("it needs " + describe_capability(d.capability) +
                           " through parameter '" + d.param + "', which '" + from.type_key +
                           "' does not declare")
          .with_prefix(what);
  }
  return check_params(to.params, params).with_prefix(what);
}

namespace {

// Calls into plugin code must not let an exception escape into the executor.
template <class F>
Status guarded(const std::string& what, F&& f) {
  try {
    return f();
  } catch (const std::exception& e) {
    return Status::error(what + " threw: " + e.what());
  } catch (...) {
    return Status::error(what + " threw an unknown exception");
  }
}

struct ResourcePlan {
  ResourceSlot* slot = nullptr;
  std::shared_ptr<const ResourceEntry> entry;
  std::unique_ptr<Resource> instance;
  ResourceContext context;
};

struct NodePlan {
  NodeSlot* slot = nullptr;
  std::shared_ptr<const OperatorEntry> entry;
  std::unique_ptr<Operator> instance;
  // What to restore on failure.
  const OperatorContract* old_contract = nullptr;
  std::vector<Resource*> old_resources;
  std::vector<Value> old_outputs;
  bool bound = false;  // binding points at the new contract/resources
};

std::string node_name(const NodeSlot& s) {
  return s.binding->graph_name + "/" + s.binding->node_id;
}

void restore(NodePlan& p) {
  if (!p.bound) return;
  NodeBinding* b = p.slot->binding;
  b->contract = p.old_contract;
  b->resources = p.old_resources;
  if (b->outputs != nullptr) {
    for (size_t i = 0; i < b->outputs->size() && i < p.old_outputs.size(); ++i)
      (*b->outputs)[i] = p.old_outputs[i];
  }
  p.bound = false;
}

Status prepare_resource(ResourcePlan& p, const std::string& new_type,
                        const ResourceLookup& lookup) {
  ResourceSlot& slot = *p.slot;
  const std::string& old_type = slot.entry->contract.type_key;
  std::string what = "resource '" + slot.context.name + "'";
  p.entry = lookup ? lookup(new_type) : nullptr;
  if (!p.entry)
    return Status::error(what + " (" + old_type + "): no resource type '" + new_type +
                         "' to swap to; a swap moves every entry to the same-named entry of the "
                         "new plugin, so plugins with different operators and state (another "
                         "algorithm) cannot replace each other in a running pipeline");
  MF_RETURN_IF_ERROR(
      check_resource_compatible(slot.entry->contract, p.entry->contract, slot.context.params)
          .with_prefix(what));
  p.context = slot.context;
  p.context.type_key = new_type;
  MF_RETURN_IF_ERROR(guarded(what + ": creating '" + new_type + "'", [&]() -> Status {
    auto r = p.entry->factory(p.context);
    if (!r.ok()) return r.status();
    p.instance = std::move(r).value();
    return p.instance ? Status() : Status::error("factory returned null");
  }));
  MF_RETURN_IF_ERROR(guarded(what + ": open() of '" + new_type + "'", [&] {
                       return p.instance->open(p.context);
                     }).with_prefix(what));
  StateDict state;
  MF_RETURN_IF_ERROR(guarded(what + ": save_state() of '" + old_type + "'", [&] {
                       return slot.resource->save_state(state);
                     }).with_prefix(what + ": save_state() of '" + old_type + "'"));
  MF_RETURN_IF_ERROR(guarded(what + ": load_state() of '" + new_type + "'", [&] {
                       return p.instance->load_state(state);
                     }).with_prefix(what + ": load_state() of '" + new_type + "'"));
  return Status();
}

Status prepare_node(NodePlan& p, const std::string& new_name, const NameMap& map,
                    const OperatorLookup& lookup, const std::map<Resource*, Resource*>& moved,
                    const TickInfo& tick) {
  NodeSlot& slot = *p.slot;
  NodeBinding* b = slot.binding;
  const std::string& old_name = slot.entry->contract.name;
  std::string what = "node '" + node_name(slot) + "'";
  if (new_name == old_name && !map(old_name).empty()) {
    // Same name (a rebuilt plugin): the lookup gives the new library's entry.
    p.entry = lookup ? lookup(new_name) : nullptr;
  } else if (new_name == old_name) {
    p.entry = slot.entry;  // only re-bound to a swapped resource
  } else {
    p.entry = lookup ? lookup(new_name) : nullptr;
  }
  if (!p.entry)
    return Status::error(what + " (" + old_name + "): no operator '" + new_name +
                         "' to swap to; a swap moves every entry to the same-named entry of the "
                         "new plugin, so plugins with different operators and state (another "
                         "algorithm) cannot replace each other in a running pipeline");
  if (p.entry != slot.entry) {
    MF_RETURN_IF_ERROR(
        check_operator_compatible(slot.entry->contract, p.entry->contract, b->params, map)
            .with_prefix(what));
  }
  MF_RETURN_IF_ERROR(guarded(what + ": creating '" + new_name + "'", [&]() -> Status {
    auto r = p.entry->factory();
    if (!r.ok()) return r.status();
    p.instance = std::move(r).value();
    return p.instance ? Status() : Status::error("factory returned null");
  }));

  // Re-point the binding and give the new instance fresh outputs, remembering the old ones.
  p.old_contract = b->contract;
  p.old_resources = b->resources;
  if (b->outputs != nullptr) p.old_outputs = *b->outputs;
  p.bound = true;
  b->contract = &p.entry->contract;
  for (Resource*& r : b->resources) {
    auto it = moved.find(r);
    if (it != moved.end()) r = it->second;
  }
  if (b->outputs != nullptr) {
    for (Value& v : *b->outputs) {
      v.metrics.clear();
      v.fill_zero();
    }
  }
  OpenContext octx(b, &tick);
  MF_RETURN_IF_ERROR(guarded(what + ": open() of '" + new_name + "'", [&] {
                       return open_operator(*p.instance, octx);
                     }).with_prefix(what + ": open() of '" + new_name + "'"));
  StateDict state;
  MF_RETURN_IF_ERROR(guarded(what + ": save_state() of '" + old_name + "'", [&] {
                       return slot.op->save_state(state);
                     }).with_prefix(what + ": save_state() of '" + old_name + "'"));
  MF_RETURN_IF_ERROR(guarded(what + ": load_state() of '" + new_name + "'", [&] {
                       return p.instance->load_state(state);
                     }).with_prefix(what + ": load_state() of '" + new_name + "'"));
  return Status();
}

}  // namespace

Result<SwapReport> swap_nodes(SwapTarget& target, const NameMap& map, const OperatorLookup& ops,
                              const ResourceLookup& resources, const TickInfo& tick) {
  if (!map) return Status::error("swap: no name map");
  for (NodeSlot* s : target.nodes) {
    if (s == nullptr || s->binding == nullptr || !s->entry || !s->op)
      return Status::error("swap: a node slot is incomplete (binding, entry and operator needed)");
  }
  for (ResourceSlot* s : target.resources) {
    if (s == nullptr || !s->entry || !s->resource)
      return Status::error("swap: a resource slot is incomplete (entry and instance needed)");
  }

  // Phase 1: prepare. Nothing the old instances see changes unless it is restored on failure.
  std::vector<ResourcePlan> rplans;
  std::map<Resource*, Resource*> moved;
  std::vector<NodePlan> nplans;
  Status failure;
  for (ResourceSlot* s : target.resources) {
    std::string to = map(s->entry->contract.type_key);
    if (to.empty()) continue;
    rplans.push_back(ResourcePlan{s, nullptr, nullptr, {}});
    failure = prepare_resource(rplans.back(), to, resources);
    if (!failure.ok()) break;
    moved[s->resource.get()] = rplans.back().instance.get();
  }
  if (failure.ok()) {
    for (NodeSlot* s : target.nodes) {
      std::string to = map(s->entry->contract.name);
      bool touches_moved = std::any_of(s->binding->resources.begin(), s->binding->resources.end(),
                                       [&](Resource* r) { return moved.count(r) != 0; });
      if (to.empty() && !touches_moved) continue;
      if (to.empty()) to = s->entry->contract.name;
      nplans.emplace_back();
      nplans.back().slot = s;
      failure = prepare_node(nplans.back(), to, map, ops, moved, tick);
      if (!failure.ok()) break;
    }
  }
  if (!failure.ok()) {
    for (auto it = nplans.rbegin(); it != nplans.rend(); ++it) {
      if (it->instance) (void)guarded("close", [&] { return it->instance->close(); });
      restore(*it);
    }
    for (ResourcePlan& p : rplans) {
      if (p.instance) (void)guarded("close", [&] { return p.instance->close(); });
    }
    return failure.with_prefix("hot swap refused, the old operators keep running");
  }

  // Phase 2: commit (cannot fail; close() problems of old instances become warnings).
  SwapReport report;
  std::vector<std::unique_ptr<Operator>> old_ops;
  std::vector<std::unique_ptr<Resource>> old_resources;
  for (NodePlan& p : nplans) {
    NodeSlot& s = *p.slot;
    report.nodes.push_back(node_name(s) + ": " + s.entry->contract.name + " -> " +
                           p.entry->contract.name);
    Status c = guarded("close", [&] { return s.op->close(); });
    if (!c.ok()) report.warnings.push_back(node_name(s) + ": close() of old: " + c.message());
    old_ops.push_back(std::move(s.op));
    s.op = std::move(p.instance);
    s.entry = std::move(p.entry);
  }
  for (ResourcePlan& p : rplans) {
    ResourceSlot& s = *p.slot;
    report.resources.push_back(s.context.name + ": " + s.entry->contract.type_key + " -> " +
                               p.entry->contract.type_key);
    Status c = guarded("close", [&] { return s.resource->close(); });
    if (!c.ok()) report.warnings.push_back(s.context.name + ": close() of old: " + c.message());
    old_resources.push_back(std::move(s.resource));
    s.resource = std::move(p.instance);
    s.entry = std::move(p.entry);
    s.context = std::move(p.context);
  }
  old_ops.clear();  // operators first: they may refer to the old resources
  old_resources.clear();
  return report;
}

}  // namespace mf
