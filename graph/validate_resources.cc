#include "graph/validate_resources.h"

#include <vector>

#include "graph/json_util.h"
#include "graph/resource_deps.h"

namespace mf {

namespace {

// Names of the resources of `p` whose type provides `capability`.
std::vector<std::string> providers(const Pipeline& p, const std::string& capability) {
  std::vector<std::string> out;
  for (const auto& r : p.resources)
    if (r.entry && r.entry->contract.provides_capability(capability)) out.push_back(r.name);
  return out;
}

Diagnostic at_param(const std::string& file, const ResourceSpec& rs, const std::string& param) {
  Diagnostic d;
  d.file = file;
  d.pointer = pointer_join(pointer_join(rs.pointer, "params"), param);
  d.param = param;
  return d;
}

}  // namespace

void check_resource_dependencies(const Pipeline& p, const std::string& file, Diagnostics& out) {
  std::vector<std::string> all_names;
  for (const auto& r : p.resources) all_names.push_back(r.name);
  for (const auto& rs : p.resources) {
    if (!rs.entry || !rs.params.is_object()) continue;
    for (const auto& dep : rs.entry->contract.dependencies) {
      auto it = rs.params.find(dep.param);
      if (it == rs.params.end() || !it->is_string()) continue;  // resolve_params reported it
      const std::string named = it->get<std::string>();
      const std::string wanted = describe_capability(dep.capability);
      const std::vector<std::string> fits = providers(p, dep.capability);
      const std::string candidates =
          fits.empty() ? "a resource providing " + wanted + " (the pipeline has none)"
                       : "the name of a resource providing " + wanted + ": one of " +
                             join_names(nearest_names(named, fits, 3));
      const int ri = p.resource_index(named);
      if (ri < 0) {
        Diagnostic d = at_param(file, rs, dep.param);
        std::vector<std::string> near = nearest_names(named, all_names, 3);
        d.message = "parameter '" + dep.param + "' of resource '" + rs.name + "' names '" + named +
                    "', which is not a resource of the pipeline" +
                    (near.empty() ? std::string() : " (resources: " + join_names(near) + ")");
        d.expected = candidates;
        d.found = "'" + named + "'";
        out.push_back(std::move(d));
        continue;
      }
      const ResourceSpec& target = p.resources[static_cast<size_t>(ri)];
      if (!target.entry) continue;  // unknown type: reported at its /type
      if (!target.entry->contract.provides_capability(dep.capability)) {
        Diagnostic d = at_param(file, rs, dep.param);
        d.message = "parameter '" + dep.param + "' of resource '" + rs.name + "' names '" + named +
                    "': resource '" + named + "' is of type " + target.type +
                    ", which does not provide " + wanted;
        d.expected = candidates;
        d.found = "resource '" + named + "' of type " + target.type;
        out.push_back(std::move(d));
      }
    }
  }
  const std::vector<ResourceDependencyEdge> edges = resource_dependency_edges(p);
  for (const auto& cycle : resource_dependency_cycles(p)) {
    // Point at the parameter that leaves the cycle's first resource towards the second.
    const int from = cycle.front();
    const int to = cycle.size() > 1 ? cycle[1] : cycle.front();
    std::string param;
    for (const auto& e : edges)
      if (e.from == from && e.to == to) {
        param = e.param;
        break;
      }
    const ResourceSpec& rs = p.resources[static_cast<size_t>(from)];
    Diagnostic d = at_param(file, rs, param);
    d.message = "resource dependency cycle: " + resource_cycle_text(p, cycle);
    d.expected = "dependencies without a cycle (each resource opens after the resources it names)";
    d.found =
        "a cycle of " + std::to_string(cycle.size()) + " resource" + (cycle.size() == 1 ? "" : "s");
    out.push_back(std::move(d));
  }
}

}  // namespace mf
