// Validation passes: resources, graphs and their nodes (ids, operators, parameters, resource
// slots, input bindings).
#include <map>

#include "graph/json_util.h"
#include "graph/validate/context.h"

namespace mf::validate {

namespace {

// Pass 2 of a graph: each node's params, uses and inputs (edges left to resolve_edges); returns
// the graph's canonical node list.
json bind_nodes(Context& cx, const json& nodes, const Pipeline& p, GraphSpec& g,
                std::vector<PendingEdge>* edges) {
  json cnodes = json::array();
  std::vector<std::string> rnames;
  for (const auto& r : p.resources) rnames.push_back(r.name);
  for (size_t i = 0; i < g.nodes.size(); ++i) {
    NodeSpec& ns = g.nodes[i];
    const json& n = nodes[i];
    json cn = json::object();
    cn["id"] = ns.id;
    cn["op"] = ns.op;
    if (!n.is_object() || !ns.entry) {
      cnodes.push_back(cn);
      continue;
    }
    const OperatorContract& oc = ns.entry->contract;
    ns.params = resolve_params(cx, get(n, "params"), oc.params, pointer_join(ns.pointer, "params"),
                               ns.id, "operator '" + oc.name + "'");
    if (ns.params.is_null()) ns.params = json::object();
    // uses
    json cuses = json::object();
    ns.resources.assign(oc.resources.size(), -1);
    const json* uses = get(n, "uses");
    std::string uptr = pointer_join(ns.pointer, "uses");
    if (uses != nullptr && !uses->is_object()) {
      cx.add(uptr, "'uses' must map resource slots to resource names", "object", found_value(*uses),
             ns.id);
      uses = nullptr;
    }
    if (uses != nullptr) {
      std::vector<std::string> slots;
      for (const auto& r : oc.resources) slots.push_back(r.slot);
      for (auto it = uses->begin(); it != uses->end(); ++it) {
        if (oc.find_resource(it.key()) == nullptr)
          cx.add(pointer_join(uptr, it.key()),
                 "operator '" + oc.name + "' has no resource slot '" + it.key() + "'",
                 slots.empty() ? "no slots" : "one of " + join_names(slots), "'" + it.key() + "'",
                 ns.id);
      }
    }
    for (size_t s = 0; s < oc.resources.size(); ++s) {
      const ResourceUse& ru = oc.resources[s];
      const json* v = uses ? get(*uses, ru.slot.c_str()) : nullptr;
      std::string sptr = pointer_join(uptr, ru.slot);
      std::string rname;
      if (v != nullptr) {
        if (!v->is_string()) {
          cx.add(sptr, "resource slot '" + ru.slot + "' must name a resource", "string",
                 found_value(*v), ns.id);
          continue;
        }
        rname = v->get<std::string>();
      } else if (p.resource_index(ru.slot) >= 0) {
        rname = ru.slot;  // default binding: the resource named like the slot
      } else {
        cx.add(uptr, "resource slot '" + ru.slot + "' is not bound",
               "a resource of type " + ru.type_key, "nothing", ns.id);
        continue;
      }
      int ri = p.resource_index(rname);
      if (ri < 0) {
        cx.add(sptr, "unknown resource '" + rname + "'",
               rnames.empty() ? "a resource declared under /resources"
                              : "one of " + join_names(nearest_names(rname, rnames)),
               "'" + rname + "'", ns.id);
        continue;
      }
      const ResourceSpec& rs = p.resources[static_cast<size_t>(ri)];
      if (ru.type_key != "*" && !rs.type.empty() && rs.type != ru.type_key) {
        cx.add(v ? sptr : uptr,
               "resource '" + rname + "' has the wrong type for slot '" + ru.slot + "'",
               ru.type_key, rs.type, ns.id);
        continue;
      }
      ns.resources[s] = ri;
      cuses[ru.slot] = rname;
    }
    // inputs
    json cin = json::object();
    ns.inputs.assign(oc.inputs.size(), InputSource{});
    const json* in = get(n, "in");
    std::string iptr = pointer_join(ns.pointer, "in");
    if (in != nullptr && !in->is_object()) {
      cx.add(iptr, "'in' must map input ports to \"node.port\"", "object", found_value(*in), ns.id);
      in = nullptr;
    }
    std::vector<std::string> in_names;
    for (const auto& pi : oc.inputs) in_names.push_back(pi.name);
    if (in != nullptr) {
      for (auto it = in->begin(); it != in->end(); ++it) {
        std::string ptr = pointer_join(iptr, it.key());
        int port = oc.input_index(it.key());
        if (port < 0) {
          cx.add(ptr, "operator '" + oc.name + "' has no input port '" + it.key() + "'",
                 in_names.empty() ? "no inputs"
                                  : "one of " + join_names(nearest_names(it.key(), in_names)),
                 "'" + it.key() + "'", ns.id, it.key());
          continue;
        }
        std::string from;
        bool delayed = false;
        const json& v = it.value();
        if (v.is_string()) {
          from = v.get<std::string>();
        } else if (v.is_object()) {
          check_keys(cx, v, ptr, {"from", "delay"}, ns.id);
          const json* f = get(v, "from");
          if (f == nullptr || !f->is_string()) {
            cx.add(ptr, "input '" + it.key() + "' needs \"from\": \"node.port\"", "\"node.port\"",
                   f ? found_value(*f) : "nothing", ns.id, it.key());
            continue;
          }
          from = f->get<std::string>();
          const json* d = get(v, "delay");
          if (d != nullptr) {
            if (!d->is_number_integer() || (d->get<int64_t>() != 1 && d->get<int64_t>() != 0)) {
              cx.add(pointer_join(ptr, "delay"), "unsupported delay for input '" + it.key() + "'",
                     "0 or 1 (ticks)", found_value(*d), ns.id, it.key());
              continue;
            }
            delayed = d->get<int64_t>() == 1;
          }
        } else {
          cx.add(ptr, "input '" + it.key() + "' must be \"node.port\" or {\"from\", \"delay\"}",
                 "\"node.port\"", found_value(v), ns.id, it.key());
          continue;
        }
        auto dot = from.rfind('.');
        if (dot == std::string::npos || dot == 0 || dot + 1 == from.size()) {
          cx.add(ptr, "input '" + it.key() + "' must name a source as \"node.port\"",
                 "\"node.port\"", "\"" + from + "\"", ns.id, it.key());
          continue;
        }
        edges->push_back(PendingEdge{static_cast<int>(i), port, from.substr(0, dot),
                                     from.substr(dot + 1), delayed, ptr});
        cin[it.key()] = delayed ? json{{"from", from}, {"delay", 1}} : json(from);
      }
    }
    cn["in"] = cin;
    cn["params"] = ns.params;
    cn["uses"] = cuses;
    if (n.contains("doc")) cn["doc"] = n["doc"];
    cnodes.push_back(cn);
  }
  return cnodes;
}

// Pass 1 of a graph (ids and operators), then pass 2, edges, order, shapes and races.
void graph(Context& cx, const json& nodes, const std::string& gptr, Pipeline& p, GraphSpec& g) {
  if (!nodes.is_array()) {
    cx.add(gptr, "a graph must be an array of nodes", "array", found_value(nodes));
    cx.canon["graphs"][g.name] = json::array();
    return;
  }
  // Pass 1: ids and operators.
  std::map<std::string, size_t> first_at;
  for (size_t i = 0; i < nodes.size(); ++i) {
    const json& n = nodes[i];
    std::string ptr = pointer_join(gptr, i);
    NodeSpec ns;
    ns.pointer = ptr;
    if (!n.is_object()) {
      cx.add(ptr, "a node must be an object", "object", found_value(n));
      g.nodes.push_back(std::move(ns));
      continue;
    }
    const json* id = get(n, "id");
    if (id == nullptr || !id->is_string() || id->get<std::string>().empty()) {
      cx.add(id ? pointer_join(ptr, "id") : ptr, "node needs a non-empty string 'id'", "string",
             id ? found_value(*id) : "nothing");
      ns.id = "#" + std::to_string(i);
    } else {
      ns.id = id->get<std::string>();
      auto [at, fresh] = first_at.emplace(ns.id, i);
      if (!fresh)
        cx.add(pointer_join(ptr, "id"), "duplicate node id '" + ns.id + "'",
               "an id unique in graph '" + g.name + "'",
               "also at " + pointer_join(gptr, at->second), ns.id);
    }
    check_keys(cx, n, ptr, {"id", "op", "in", "params", "uses", "doc"}, ns.id);
    const json* op = get(n, "op");
    if (op == nullptr || !op->is_string()) {
      cx.add(op ? pointer_join(ptr, "op") : ptr, "node needs an operator name 'op'", "string",
             op ? found_value(*op) : "nothing", ns.id);
    } else {
      ns.op = op->get<std::string>();
      ns.entry = cx.registry.acquire_operator(ns.op);
      if (!ns.entry)
        cx.add(pointer_join(ptr, "op"), "unknown operator '" + ns.op + "'",
               "one of " + join_names(cx.registry.nearest_operator_names(ns.op, 3)),
               "'" + ns.op + "'", ns.id);
    }
    g.nodes.push_back(std::move(ns));
  }
  std::vector<PendingEdge> edges;
  std::vector<std::string> ids;
  for (const auto& ns : g.nodes) ids.push_back(ns.id);
  cx.canon["graphs"][g.name] = bind_nodes(cx, nodes, p, g, &edges);
  resolve_edges(cx, g, edges, ids);
  order_and_check(cx, p, g, gptr);
}

}  // namespace

void resources(Context& cx, const json& j, Pipeline& p) {
  cx.canon["resources"] = json::object();
  cx.resolved_root["resources"] = json::object();
  const json* rs = get(j, "resources");
  if (rs == nullptr) return;
  if (!rs->is_object()) {
    cx.add("/resources", "'resources' must be an object", "object", found_value(*rs));
    return;
  }
  for (auto it = rs->begin(); it != rs->end(); ++it) {
    std::string ptr = pointer_join("/resources", it.key());
    const json& r = it.value();
    ResourceSpec spec;
    spec.name = it.key();
    spec.pointer = ptr;
    if (!r.is_object()) {
      cx.add(ptr, "a resource must be an object {\"type\", \"params\"}", "object", found_value(r));
      p.resources.push_back(std::move(spec));
      continue;
    }
    check_keys(cx, r, ptr, {"type", "params", "doc"});
    const json* type = get(r, "type");
    if (type == nullptr || !type->is_string()) {
      cx.add(type ? pointer_join(ptr, "type") : ptr, "resource '" + spec.name + "' needs a type",
             "string", type ? found_value(*type) : "nothing");
    } else {
      spec.type = type->get<std::string>();
      spec.entry = cx.registry.acquire_resource(spec.type);
      if (!spec.entry) {
        cx.add(pointer_join(ptr, "type"), "unknown resource type '" + spec.type + "'",
               "one of " + join_names(cx.registry.nearest_resource_names(spec.type, 3)),
               "'" + spec.type + "'");
      } else {
        spec.params =
            resolve_params(cx, get(r, "params"), spec.entry->contract.params,
                           pointer_join(ptr, "params"), "", "resource '" + spec.name + "'");
      }
    }
    if (spec.params.is_null()) spec.params = json::object();
    json cr = {{"type", spec.type}, {"params", spec.params}};
    if (r.contains("doc")) cr["doc"] = r["doc"];
    cx.canon["resources"][spec.name] = cr;
    cx.resolved_root["resources"][spec.name] = cr;
    p.resources.push_back(std::move(spec));
  }
}

void graphs(Context& cx, const json& j, Pipeline& p) {
  cx.canon["graphs"] = json::object();
  const json* gs = get(j, "graphs");
  if (gs == nullptr) {
    cx.add("", "missing required key 'graphs'", "object of graphs", "nothing");
    return;
  }
  if (!gs->is_object()) {
    cx.add("/graphs", "'graphs' must be an object of named node lists", "object", found_value(*gs));
    return;
  }
  const json* gopts = get(j, "graph_options");
  if (gopts != nullptr && !gopts->is_object()) {
    cx.add("/graph_options", "'graph_options' must be an object", "object", found_value(*gopts));
    gopts = nullptr;
  }
  if (gopts != nullptr) {
    cx.canon["graph_options"] = json::object();
    for (auto it = gopts->begin(); it != gopts->end(); ++it) {
      std::string ptr = pointer_join("/graph_options", it.key());
      if (!gs->contains(it.key())) {
        std::vector<std::string> names;
        for (auto g = gs->begin(); g != gs->end(); ++g) names.push_back(g.key());
        cx.add(ptr, "options for unknown graph '" + it.key() + "'",
               "one of " + join_names(nearest_names(it.key(), names)), "'" + it.key() + "'");
      }
      if (it.value().is_object()) check_keys(cx, it.value(), ptr, {"block_rows"});
    }
  }
  for (auto it = gs->begin(); it != gs->end(); ++it) {
    GraphSpec g;
    g.name = it.key();
    g.block_rows = p.block_rows;
    if (gopts != nullptr) {
      const json* o = get(*gopts, it.key().c_str());
      if (o != nullptr && o->is_object()) {
        const json* br = get(*o, "block_rows");
        if (br != nullptr) {
          if (br->is_number_integer() && br->get<int64_t>() >= 1)
            g.block_rows = br->get<int64_t>();
          else
            cx.add(pointer_join(pointer_join("/graph_options", it.key()), "block_rows"),
                   "bad value for 'block_rows'", "int >= 1", found_value(*br));
        }
        cx.canon["graph_options"][it.key()] = {{"block_rows", g.block_rows}};
      }
    }
    graph(cx, it.value(), pointer_join("/graphs", it.key()), p, g);
    p.graphs.push_back(std::move(g));
  }
}

}  // namespace mf::validate
