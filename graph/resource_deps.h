// The dependency graph of a pipeline's resources (graph/resource.h, ResourceContract::
// dependencies): which resource names which through a declared dependency parameter, the order
// in which the runtime opens them, and the cycles validation refuses.
#pragma once

#include <string>
#include <vector>

#include "base/status.h"
#include "graph/pipeline.h"

namespace mf {

// Resource `from` depends on resource `to` through its parameter `param` (indices into
// Pipeline::resources).
struct ResourceDependencyEdge {
  int from = -1;
  int to = -1;
  std::string param;
};

// Every declared dependency whose parameter holds the name of a resource of `p` (resources of an
// unknown type and parameters that name nothing are left out: validation reports those).
std::vector<ResourceDependencyEdge> resource_dependency_edges(const Pipeline& p);

// Resource indices in open order: every resource after the resources it depends on; among the
// resources ready at the same time the lowest index first, so that a pipeline without
// dependencies opens in name order (Pipeline::resources is sorted by name). An error naming a
// cycle ("a -> b -> a") when there is one.
Result<std::vector<int>> resource_open_order(const Pipeline& p);

// Dependency cycles, each as the resource indices [a, b, ...] of a -> b -> ... -> a, found by a
// depth-first search in index order (at least one per cyclic group of resources).
std::vector<std::vector<int>> resource_dependency_cycles(const Pipeline& p);

// "a -> b -> a"
std::string resource_cycle_text(const Pipeline& p, const std::vector<int>& cycle);

}  // namespace mf
