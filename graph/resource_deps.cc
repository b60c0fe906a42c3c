#include "graph/resource_deps.h"

#include <algorithm>
#include <cstdint>
#include <functional>
#include <queue>

namespace mf {

std::vector<ResourceDependencyEdge> resource_dependency_edges(const Pipeline& p) {
  std::vector<ResourceDependencyEdge> edges;
  for (size_t i = 0; i < p.resources.size(); ++i) {
    const ResourceSpec& rs = p.resources[i];
    if (!rs.entry || !rs.params.is_object()) continue;
    for (const auto& d : rs.entry->contract.dependencies) {
      auto it = rs.params.find(d.param);
      if (it == rs.params.end() || !it->is_string()) continue;
      const int to = p.resource_index(it->get<std::string>());
      if (to >= 0) edges.push_back({static_cast<int>(i), to, d.param});
    }
  }
  return edges;
}

namespace {
// deps[i]: the resources i depends on, in declaration order.
std::vector<std::vector<int>> dependency_lists(const Pipeline& p) {
  std::vector<std::vector<int>> deps(p.resources.size());
  for (const auto& e : resource_dependency_edges(p))
    deps[static_cast<size_t>(e.from)].push_back(e.to);
  return deps;
}
}  // namespace

std::vector<std::vector<int>> resource_dependency_cycles(const Pipeline& p) {
  const auto deps = dependency_lists(p);
  enum Color : uint8_t { kWhite, kGrey, kBlack };
  std::vector<Color> color(deps.size(), kWhite);
  std::vector<int> stack;
  std::vector<std::vector<int>> cycles;
  std::function<void(int)> visit = [&](int u) {
    color[static_cast<size_t>(u)] = kGrey;
    stack.push_back(u);
    for (int v : deps[static_cast<size_t>(u)]) {
      if (color[static_cast<size_t>(v)] == kGrey) {
        // A back edge u -> v closes the cycle v -> ... -> u -> v on the stack.
        auto from = std::find(stack.begin(), stack.end(), v);
        cycles.emplace_back(from, stack.end());
      } else if (color[static_cast<size_t>(v)] == kWhite) {
        visit(v);
      }
    }
    stack.pop_back();
    color[static_cast<size_t>(u)] = kBlack;
  };
  for (size_t i = 0; i < deps.size(); ++i)
    if (color[i] == kWhite) visit(static_cast<int>(i));
  return cycles;
}

std::string resource_cycle_text(const Pipeline& p, const std::vector<int>& cycle) {
  std::string s;
  for (int i : cycle) s += p.resources[static_cast<size_t>(i)].name + " -> ";
  if (!cycle.empty()) s += p.resources[static_cast<size_t>(cycle.front())].name;
  return s;
}

Result<std::vector<int>> resource_open_order(const Pipeline& p) {
  const auto deps = dependency_lists(p);
  const size_t n = deps.size();
  std::vector<int> waiting(n, 0);               // unopened dependencies per resource
  std::vector<std::vector<int>> dependents(n);  // reverse edges
  for (size_t i = 0; i < n; ++i) {
    for (int d : deps[i]) {
      ++waiting[i];
      dependents[static_cast<size_t>(d)].push_back(static_cast<int>(i));
    }
  }
  // Kahn's algorithm with the lowest ready index first: name order wherever the dependencies
  // leave a choice.
  std::priority_queue<int, std::vector<int>, std::greater<>> ready;
  for (size_t i = 0; i < n; ++i)
    if (waiting[i] == 0) ready.push(static_cast<int>(i));
  std::vector<int> order;
  order.reserve(n);
  while (!ready.empty()) {
    const int i = ready.top();
    ready.pop();
    order.push_back(i);
    for (int d : dependents[static_cast<size_t>(i)])
      if (--waiting[static_cast<size_t>(d)] == 0) ready.push(d);
  }
  if (order.size() != n) {
    const auto cycles = resource_dependency_cycles(p);
    return Status::error("resource dependency cycle: " +
                         (cycles.empty() ? std::string("?") : resource_cycle_text(p, cycles[0])));
  }
  return order;
}

}  // namespace mf
