#include "tools/marlflow/builtins.h"

#include "graph/core/core_ops.h"
#include "operators/curriculum/curriculum_ops.h"
#include "operators/env/env_ops.h"
#include "operators/metrics/metrics_ops.h"
#include "operators/policy/policy_ops.h"

namespace mf::cli {

// Add each domain's register_<domain>_operators(Registry&) call here as the wrappers land.
Status register_builtins(Registry& registry) {
  MF_RETURN_IF_ERROR(register_core_operators(registry));
  MF_RETURN_IF_ERROR(register_env_operators(registry));
  MF_RETURN_IF_ERROR(register_curriculum_operators(registry));
  MF_RETURN_IF_ERROR(register_metrics_operators(registry));
  MF_RETURN_IF_ERROR(register_policy_operators(registry));
  return Status();
}

}  // namespace mf::cli
