// Hot swap of operators and resources at a tick boundary, over a minimal view of a built graph:
// node slots (binding + entry + operator instance) and resource slots (context + entry +
// instance). Two phases: prepare every replacement (contract check, create, open, state handed
// over through save_state/load_state), then commit all of them; if anything fails in the first
// phase the bindings and outputs are restored and the old instances keep running.
#pragma once

#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "base/status.h"
#include "graph/operator.h"
#include "graph/registry.h"
#include "graph/resource.h"

namespace mf {

// One node of a built graph as the swap sees it. The executor owns the binding.
struct NodeSlot {
  NodeBinding* binding = nullptr;
  std::shared_ptr<const OperatorEntry> entry;
  std::unique_ptr<Operator> op;
};

// One live resource. `context` is what the resource was opened with (its params pointer must
// stay valid).
struct ResourceSlot {
  ResourceContext context;
  std::shared_ptr<const ResourceEntry> entry;
  std::unique_ptr<Resource> resource;
};

// Everything of one running pipeline that may be swapped. It must list every node that is bound
// to a resource that can be swapped (such nodes get a fresh instance of their operator, opened
// against the new resource, with their state handed over).
struct SwapTarget {
  std::vector<NodeSlot*> nodes;
  std::vector<ResourceSlot*> resources;
};

struct SwapReport {
  std::vector<std::string> nodes;      // "graph/node: a.scale -> b.scale"
  std::vector<std::string> resources;  // "name: a.gain -> b.gain"
  std::vector<std::string> warnings;   // e.g. close() of an old instance failed after the commit
};

// Maps an entry name to its replacement; "" leaves the entry alone.
using NameMap = std::function<std::string(std::string_view)>;
// "from.x" -> "to.x"; names without the "from." prefix are left alone.
NameMap prefix_name_map(std::string from_plugin, std::string to_plugin);

using OperatorLookup = std::function<std::shared_ptr<const OperatorEntry>(std::string_view)>;
using ResourceLookup = std::function<std::shared_ptr<const ResourceEntry>(std::string_view)>;
OperatorLookup registry_operator_lookup(const Registry& registry);
ResourceLookup registry_resource_lookup(const Registry& registry);

// Whether `to` can take the place of `from` in a node whose resolved parameters are `params`:
// the same input and output ports (names, order, types, shapes, optionality), the same
// shardability, the same resource slots and access (types equal or mapped by `map`), and every
// parameter of `to` present in `params` with a valid value. The error names the first mismatch.
Status check_operator_compatible(const OperatorContract& from, const OperatorContract& to,
                                 const nlohmann::json* params, const NameMap& map);
// Every capability of `from` provided by `to`, every dependency of `to` declared by `from` (same
// parameter and capability), and every parameter of `to` present in `params` and valid.
Status check_resource_compatible(const ResourceContract& from, const ResourceContract& to,
                                 const nlohmann::json* params);

// Swaps every resource whose type maps to a new name and every node whose operator maps to a
// new name (or that is bound to a swapped resource). Order per replacement: create, open,
// old.save_state -> new.load_state. Old instances are closed after the commit.
Result<SwapReport> swap_nodes(SwapTarget& target, const NameMap& map, const OperatorLookup& ops,
                              const ResourceLookup& resources, const TickInfo& tick);

}  // namespace mf
