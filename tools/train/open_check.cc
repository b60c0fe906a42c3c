#include "tools/train/open_check.h"

#include <memory>

#include "graph/runtime.h"

namespace mf::train {

void check_opens(const Pipeline& pipeline, Registry& registry, const LoadOptions& options,
                 Diagnostics& out) {
  (void)registry;
  (void)options;
  RuntimeOptions ro;
  ro.executor = ExecutorKind::kSerial;  // no thread arena for an open that runs nothing
  // Runtime::create takes shared ownership; the pass only borrows the pipeline.
  std::shared_ptr<const Pipeline> borrowed(&pipeline, [](const Pipeline*) {});
  auto rt = Runtime::create(borrowed, ro);
  if (rt.ok()) return;
  const std::string why = rt.status().message();
  Diagnostic d;
  d.file = pipeline.file;
  d.message = "opening the pipeline failed: " + why;
  // Runtime::create prefixes a resource's problem with "resource '<name>' (<type>)".
  for (const auto& r : pipeline.resources)
    if (why.rfind("resource '" + r.name + "'", 0) == 0) d.pointer = "/resources/" + r.name;
  // A graph's: "opening graph '<graph>': node '<id>' (<op>)".
  for (const auto& g : pipeline.graphs) {
    if (!d.pointer.empty() || why.rfind("opening graph '" + g.name + "'", 0) != 0) continue;
    d.pointer = "/graphs/" + g.name;
    for (size_t i = 0; i < g.nodes.size(); ++i)
      if (why.find(": node '" + g.nodes[i].id + "'") != std::string::npos) {
        d.pointer = g.nodes[i].pointer;
        d.node = g.nodes[i].id;
      }
  }
  out.push_back(d);
}

}  // namespace mf::train
