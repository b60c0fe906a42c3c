// Validation of declared resource dependencies (one pass of the pipeline Validator).
#pragma once

#include <string>

#include "graph/diagnostic.h"
#include "graph/pipeline.h"

namespace mf {

// For every resource of `p` and every dependency its contract declares: the parameter names a
// resource of the pipeline, that resource's type provides the required capability, and no
// resource depends on itself through a chain (a -> b -> a). One Diagnostic per problem, at
// /resources/<name>/params/<param>, with `file`. Needs p.resources resolved (params, entries);
// resources of an unknown type and non-string parameter values are skipped (already reported).
void check_resource_dependencies(const Pipeline& p, const std::string& file, Diagnostics& out);

}  // namespace mf
