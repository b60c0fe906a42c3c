// marlflow validate FILE [--canonical]: every problem at once, or the canonical pipeline.
#include <iostream>

#include "tools/marlflow/commands.h"

namespace mf::cli {

void add_validate_command(CLI::App& app) {
  auto args = std::make_shared<PipelineArgs>();
  auto canonical = std::make_shared<bool>(false);
  CLI::App* cmd = app.add_subcommand("validate", "validate a pipeline; print all problems");
  add_pipeline_args(cmd, args);
  cmd->add_flag("--canonical", *canonical, "print the pipeline with every default filled in");
  cmd->callback([args, canonical] {
    LoadResult r = load_pipeline(*args);
    if (!r.ok()) throw Exit{1};
    if (*canonical) {
      std::cout << r.pipeline->canonical.dump(2) << "\n";
    } else {
      size_t nodes = 0;
      for (const auto& g : r.pipeline->graphs) nodes += g.nodes.size();
      std::cout << "ok: pipeline '" << r.pipeline->name << "' (" << r.pipeline->graphs.size()
                << " graphs, " << nodes << " nodes, " << r.pipeline->resources.size()
                << " resources)\n";
    }
  });
}

}  // namespace mf::cli
