// Test-only operators: testing.feed (a tensor the test sets), testing.fail (fails on purpose),
// testing.probe + testing.rendezvous (proves two nodes overlap; the one node body that waits).
#pragma once

#include <string>

#include "graph/registry.h"
#include "graph/value.h"

namespace mf::testing {

Status register_testing_operators(Registry& registry);

// Tensors fed by testing.feed nodes, by key. Set before building, or between ticks.
void set_feed(const std::string& key, const Tensor& t);
const Tensor* find_feed(const std::string& key);

}  // namespace mf::testing
