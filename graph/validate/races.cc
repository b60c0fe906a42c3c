// Validation pass: resource races. Two nodes of one graph that touch the same resource, one of
// them writing, must be ordered by a path; otherwise the parallel executor may run them at once.
#include <map>

#include "graph/json_util.h"
#include "graph/validate/context.h"

namespace mf::validate {

void races(Context& cx, Pipeline& p, GraphSpec& g, const std::vector<std::vector<int>>& succ) {
  const size_t n = g.nodes.size();
  std::vector<std::vector<bool>> reach(n, std::vector<bool>(n, false));
  for (auto it = g.topo.rbegin(); it != g.topo.rend(); ++it) {
    size_t u = static_cast<size_t>(*it);
    for (int v : succ[u]) {
      reach[u][static_cast<size_t>(v)] = true;
      for (size_t w = 0; w < n; ++w)
        if (reach[static_cast<size_t>(v)][w]) reach[u][w] = true;
    }
  }
  struct Touch {
    int node;
    size_t slot;
    Access access;
  };
  std::map<int, std::vector<Touch>> by_resource;
  for (size_t i = 0; i < n; ++i) {
    const NodeSpec& ns = g.nodes[i];
    if (!ns.entry) continue;
    for (size_t s = 0; s < ns.resources.size(); ++s)
      if (ns.resources[s] >= 0)
        by_resource[ns.resources[s]].push_back(
            Touch{static_cast<int>(i), s, ns.contract().resources[s].access});
  }
  for (const auto& [ri, touches] : by_resource) {
    for (size_t a = 0; a < touches.size(); ++a) {
      for (size_t b = a + 1; b < touches.size(); ++b) {
        const Touch& x = touches[a];
        const Touch& y = touches[b];
        if (x.node == y.node) continue;
        if (x.access == Access::kRead && y.access == Access::kRead) continue;
        size_t u = static_cast<size_t>(x.node), v = static_cast<size_t>(y.node);
        if (reach[u][v] || reach[v][u]) continue;
        const NodeSpec& nx = g.nodes[u];
        const NodeSpec& ny = g.nodes[v];
        const std::string& rname = p.resources[static_cast<size_t>(ri)].name;
        cx.add(pointer_join(pointer_join(ny.pointer, "uses"), ny.contract().resources[y.slot].slot),
               "resource race on '" + rname + "': '" + nx.id + "' (" +
                   std::string(access_name(x.access)) + ") and '" + ny.id + "' (" +
                   std::string(access_name(y.access)) + ") have no path between them",
               "a path between nodes that touch '" + rname + "' where one writes",
               "independent nodes '" + nx.id + "' and '" + ny.id + "'", ny.id);
      }
    }
  }
}

}  // namespace mf::validate
