// Validation passes over a graph's edges: sources, ports and types of the input bindings,
// unconnected inputs, cycles and the topological order, static shapes.
#include <algorithm>
#include <exception>
#include <functional>
#include <set>

#include "graph/json_util.h"
#include "graph/validate/context.h"

namespace mf::validate {

namespace {

std::string shape_text(const std::vector<std::string>& dims) {
  return "[" + join_names(dims) + "]";
}

}  // namespace

void resolve_edges(Context& cx, GraphSpec& g, const std::vector<PendingEdge>& edges,
                   const std::vector<std::string>& ids) {
  for (const auto& e : edges) {
    NodeSpec& dst = g.nodes[static_cast<size_t>(e.node)];
    const PortSpec& ip = dst.contract().inputs[static_cast<size_t>(e.port_in)];
    int src = g.node_index(e.src_node);
    if (src < 0) {
      cx.add(e.ptr, "input '" + ip.name + "' reads unknown node '" + e.src_node + "'",
             "one of " + join_names(nearest_names(e.src_node, ids)), "'" + e.src_node + "'", dst.id,
             ip.name);
      continue;
    }
    const NodeSpec& sn = g.nodes[static_cast<size_t>(src)];
    if (!sn.entry) continue;  // already reported
    int sport = sn.contract().output_index(e.src_port);
    if (sport < 0) {
      std::vector<std::string> outs;
      for (const auto& op : sn.contract().outputs) outs.push_back(op.name);
      cx.add(e.ptr, "node '" + sn.id + "' (" + sn.op + ") has no output port '" + e.src_port + "'",
             outs.empty() ? "no outputs" : "one of " + join_names(nearest_names(e.src_port, outs)),
             "'" + e.src_port + "'", dst.id, ip.name);
      continue;
    }
    const PortSpec& op = sn.contract().outputs[static_cast<size_t>(sport)];
    if (op.type_key != ip.type_key) {
      cx.add(e.ptr, "type mismatch on input '" + ip.name + "'", ip.type_key, op.type_key, dst.id,
             ip.name);
      continue;
    }
    dst.inputs[static_cast<size_t>(e.port_in)] = InputSource{src, sport, e.delayed};
  }
  // Unconnected inputs.
  std::set<std::pair<int, int>> connected;
  for (const auto& e : edges) connected.insert({e.node, e.port_in});
  for (size_t i = 0; i < g.nodes.size(); ++i) {
    const NodeSpec& ns = g.nodes[i];
    if (!ns.entry) continue;
    for (size_t k = 0; k < ns.contract().inputs.size(); ++k) {
      const PortSpec& ip = ns.contract().inputs[k];
      if (!ip.optional && !connected.count({static_cast<int>(i), static_cast<int>(k)}))
        cx.add(pointer_join(ns.pointer, "in"), "input '" + ip.name + "' is not connected",
               "\"node.port\" of type " + ip.type_key, "nothing", ns.id, ip.name);
    }
  }
}

void order_and_check(Context& cx, Pipeline& p, GraphSpec& g, const std::string& gptr) {
  const size_t n = g.nodes.size();
  g.preds.assign(n, {});
  std::vector<std::vector<int>> succ(n);
  for (size_t i = 0; i < n; ++i) {
    for (const auto& in : g.nodes[i].inputs) {
      if (in.node < 0 || in.delayed) continue;
      auto& pr = g.preds[i];
      if (std::find(pr.begin(), pr.end(), in.node) == pr.end()) {
        pr.push_back(in.node);
        succ[static_cast<size_t>(in.node)].push_back(static_cast<int>(i));
      }
    }
  }
  // Cycles: DFS with colours; each back edge prints its cycle.
  std::vector<int> colour(n, 0), stack;
  bool cyclic = false;
  std::function<void(int)> dfs = [&](int u) {
    colour[static_cast<size_t>(u)] = 1;
    stack.push_back(u);
    for (int v : succ[static_cast<size_t>(u)]) {
      if (colour[static_cast<size_t>(v)] == 0) {
        dfs(v);
      } else if (colour[static_cast<size_t>(v)] == 1) {
        cyclic = true;
        std::string path;
        auto it = std::find(stack.begin(), stack.end(), v);
        for (; it != stack.end(); ++it) path += g.nodes[static_cast<size_t>(*it)].id + " -> ";
        path += g.nodes[static_cast<size_t>(v)].id;
        cx.add(gptr, "cycle in graph '" + g.name + "': " + path,
               "a DAG (use {\"from\": ..., \"delay\": 1} for previous-tick values)", path,
               g.nodes[static_cast<size_t>(v)].id);
      }
    }
    stack.pop_back();
    colour[static_cast<size_t>(u)] = 2;
  };
  for (size_t i = 0; i < n; ++i)
    if (colour[i] == 0) dfs(static_cast<int>(i));
  if (cyclic) return;
  // Topological order (stable: declaration order among ready nodes).
  std::vector<int> indeg(n, 0);
  for (size_t i = 0; i < n; ++i) indeg[i] = static_cast<int>(g.preds[i].size());
  std::vector<bool> done(n, false);
  for (size_t round = 0; round < n; ++round) {
    for (size_t i = 0; i < n; ++i) {
      if (!done[i] && indeg[i] == 0) {
        done[i] = true;
        g.topo.push_back(static_cast<int>(i));
        for (int v : succ[i]) --indeg[static_cast<size_t>(v)];
        break;
      }
    }
  }
  shapes(cx, p, g);
  races(cx, p, g, succ);
}

void shapes(Context& cx, Pipeline& p, GraphSpec& g) {
  auto unify = [&](NodeSpec& ns, size_t k, bool report) {
    const InputSource& in = ns.inputs[k];
    const PortSpec& ip = ns.contract().inputs[k];
    if (in.node < 0 || ip.shape.empty()) return;
    const NodeSpec& src = g.nodes[static_cast<size_t>(in.node)];
    if (!src.entry || src.out_known.empty() || !src.out_known[static_cast<size_t>(in.port)]) return;
    const Shape& s = src.out_shapes[static_cast<size_t>(in.port)];
    std::string ptr = pointer_join(pointer_join(ns.pointer, "in"), ip.name);
    if (s.rank() != static_cast<int>(ip.shape.size())) {
      if (report)
        cx.add(ptr, "shape mismatch on input '" + ip.name + "' (rank)", shape_text(ip.shape),
               s.to_string(), ns.id, ip.name);
      return;
    }
    for (int d = 0; d < s.rank(); ++d) {
      const std::string& dim = ip.shape[static_cast<size_t>(d)];
      auto v = eval_dim(dim, ns.symbols);
      if (v) {
        if (*v != s[d] && report) {
          std::vector<std::string> exp;
          for (const auto& x : ip.shape) {
            auto e = eval_dim(x, ns.symbols);
            exp.push_back(e ? std::to_string(*e) : x);
          }
          cx.add(ptr,
                 "shape mismatch on input '" + ip.name + "' at dim " + std::to_string(d) + " (" +
                     dim + ")",
                 shape_text(exp), s.to_string(), ns.id, ip.name);
          return;
        }
      } else if (dim != "?" && dim_symbols(dim).size() == 1 && dim == dim_symbols(dim)[0]) {
        (void)ns.symbols.bind(dim, s[d]);
      }
    }
  };
  for (int idx : g.topo) {
    NodeSpec& ns = g.nodes[static_cast<size_t>(idx)];
    if (!ns.entry) continue;
    const OperatorContract& oc = ns.contract();
    if (oc.bind) {
      BindContext bc;
      bc.params = &ns.params;
      for (size_t s = 0; s < oc.resources.size(); ++s) {
        int ri = ns.resources[s];
        bc.resource_params.emplace_back(
            oc.resources[s].slot, ri >= 0 ? &p.resources[static_cast<size_t>(ri)].params : nullptr);
      }
      Status st;
      try {
        st = oc.bind(bc, ns.symbols);
      } catch (const std::exception& e) {
        st = Status::error(std::string("shape binder threw: ") + e.what());
      }
      if (!st.ok()) cx.add(ns.pointer, "cannot bind shapes: " + st.message(), "", "", ns.id);
    }
    for (size_t k = 0; k < ns.inputs.size(); ++k)
      if (!ns.inputs[k].delayed) unify(ns, k, true);
    ns.out_shapes.assign(oc.outputs.size(), Shape());
    ns.out_known.assign(oc.outputs.size(), false);
    for (size_t o = 0; o < oc.outputs.size(); ++o) {
      const PortSpec& op = oc.outputs[o];
      if (value_kind_of(op.type_key) != ValueKind::kTensor || op.shape.empty()) continue;
      Shape s;
      bool known = static_cast<int>(op.shape.size()) <= Shape::kMaxRank;
      bool overflow = false;
      for (const auto& dim : op.shape) {
        bool dim_overflow = false;
        auto v = eval_dim(dim, ns.symbols, &dim_overflow);
        overflow = overflow || dim_overflow;
        if (!v) {
          known = false;
          break;
        }
        s.push_back(*v);
      }
      // A size product that wraps would allocate a wrong (even empty) tensor and "succeed".
      if (overflow || (known && !s.checked_numel())) {
        std::string values;
        for (const auto& [sym, v] : ns.symbols.entries())
          values += (values.empty() ? "" : ", ") + sym + " = " + std::to_string(v);
        cx.add(ns.pointer,
               "output '" + op.name + "' of shape " + shape_text(op.shape) +
                   " is too large: its size in bytes does not fit in 64 bits (from the node's "
                   "parameters or its resource's: " +
                   values + ")",
               "a shape of at most 2^63 bytes", known ? s.to_string() : shape_text(op.shape), ns.id,
               op.name);
        known = false;
      }
      ns.out_known[o] = known;
      if (known) ns.out_shapes[o] = s;
    }
  }
  // Delayed inputs are checked once every node's output shape is known.
  for (int idx : g.topo) {
    NodeSpec& ns = g.nodes[static_cast<size_t>(idx)];
    if (!ns.entry) continue;
    for (size_t k = 0; k < ns.inputs.size(); ++k)
      if (ns.inputs[k].delayed) unify(ns, k, true);
  }
}

}  // namespace mf::validate
