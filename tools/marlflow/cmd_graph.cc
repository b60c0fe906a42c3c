// marlflow graph FILE --dot: the graphs of a pipeline in Graphviz DOT.
#include <iostream>

#include "tools/marlflow/commands.h"

namespace mf::cli {

void add_graph_command(CLI::App& app) {
  auto args = std::make_shared<PipelineArgs>();
  auto dot = std::make_shared<bool>(false);
  CLI::App* cmd = app.add_subcommand("graph", "print a pipeline's graphs");
  add_pipeline_args(cmd, args);
  cmd->add_flag("--dot", *dot, "Graphviz DOT (the default and only format)");
  // The callback owns `dot` with `args`: CLI11 writes the flag through the reference above while
  // parsing, after this function returned (issue 13 row 18: a heap-use-after-free before).
  cmd->callback([args, dot] {
    LoadResult r = load_pipeline(*args);
    if (!r.ok()) throw Exit{1};
    const Pipeline& p = *r.pipeline;
    std::cout << "digraph \"" << p.name << "\" {\n  rankdir=LR;\n  node [shape=box];\n";
    for (const auto& res : p.resources)
      std::cout << "  \"res:" << res.name << "\" [shape=ellipse, label=\"" << res.name << "\\n"
                << res.type << "\"];\n";
    for (const auto& g : p.graphs) {
      std::cout << "  subgraph \"cluster_" << g.name << "\" {\n    label=\"" << g.name << "\";\n";
      for (const auto& n : g.nodes)
        std::cout << "    \"" << g.name << ":" << n.id << "\" [label=\"" << n.id << "\\n"
                  << n.op << (n.contract().shardable ? " (shardable)" : "") << "\"];\n";
      std::cout << "  }\n";
      for (const auto& n : g.nodes) {
        for (size_t k = 0; k < n.inputs.size(); ++k) {
          const auto& in = n.inputs[k];
          if (in.node < 0) continue;
          const auto& src = g.nodes[static_cast<size_t>(in.node)];
          std::cout << "  \"" << g.name << ":" << src.id << "\" -> \"" << g.name << ":" << n.id
                    << "\" [label=\"" << src.contract().outputs[static_cast<size_t>(in.port)].name
                    << " -> " << n.contract().inputs[k].name << "\""
                    << (in.delayed ? ", style=dashed, constraint=false" : "") << "];\n";
        }
        for (size_t s = 0; s < n.resources.size(); ++s) {
          if (n.resources[s] < 0) continue;
          const auto& rs = p.resources[static_cast<size_t>(n.resources[s])];
          const bool w = n.contract().resources[s].access == Access::kWrite;
          std::cout << "  \"" << g.name << ":" << n.id << "\" -> \"res:" << rs.name
                    << "\" [style=dotted, dir=" << (w ? "forward" : "back") << ", label=\""
                    << (w ? "write" : "read") << "\"];\n";
        }
      }
    }
    std::cout << "}\n";
  });
}

}  // namespace mf::cli
