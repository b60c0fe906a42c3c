// The validation pass that opens the pipeline (LoadOptions::passes): resources in dependency
// order, then every graph, exactly as a run would, with nothing executed. What only an open can
// tell (a discrete policy on a continuous env, a capacity that does not fit the episode length,
// any plugin's own check of its dependencies) becomes a diagnostic at /resources/<name> (or at
// the graph), before a run directory exists. The memory check runs first, so nothing opened
// here can be larger than the limit allows. Every marlflow command that loads a pipeline adds it.
#pragma once

#include "graph/pipeline.h"

namespace mf::train {

void check_opens(const Pipeline& pipeline, Registry& registry, const LoadOptions& options,
                 Diagnostics& out);

}  // namespace mf::train
