// The one place the host registers every built-in domain's operators.
#pragma once

#include "graph/registry.h"

namespace mf::cli {

Status register_builtins(Registry& registry);

}  // namespace mf::cli
