// Graph wrappers of the reference policies (target mf_policy_ops): policy.random and
// policy.oracle. Both read the env.simple_spread resource (for E, N and, for the oracle, the
// state).
#pragma once

#include "graph/registry.h"

namespace mf {

// Registers policy.random and policy.oracle.
Status register_policy_operators(Registry& registry);

}  // namespace mf
