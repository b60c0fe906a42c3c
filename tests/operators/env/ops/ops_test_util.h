// Shared helpers of the operator-wrapper tests: the test registry with every domain wrapper.
#pragma once

#include <string>

#include "graph/pipeline.h"
#include "graph/registry.h"
#include "graph/testing/harness.h"
#include "operators/curriculum/curriculum_ops.h"
#include "operators/env/env_ops.h"
#include "operators/metrics/metrics_ops.h"
#include "operators/policy/policy_ops.h"

namespace mf::testing {

// test_registry() (core.*, testing.*) plus env.*, curriculum.*, metrics.*, policy.*.
inline Registry& ops_registry() {
  static Registry& reg = []() -> Registry& {
    Registry& r = test_registry();
    (void)register_env_operators(r);
    (void)register_curriculum_operators(r);
    (void)register_metrics_operators(r);
    (void)register_policy_operators(r);
    return r;
  }();
  return reg;
}

inline std::string source_path(const std::string& rel) {
  return std::string(MF_SOURCE_DIR) + "/" + rel;
}

}  // namespace mf::testing
