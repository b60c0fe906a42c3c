// Core test and demo operators (core.*) and the core.accumulator resource.
#pragma once

#include <cstdint>

#include "graph/registry.h"
#include "graph/resource.h"
#include "graph/value.h"

namespace mf {

// Registers core.constant, core.noise, core.add, core.scale, core.copy, core.sum_rows,
// core.accumulate, core.read_accumulator, core.counter, core.stats and core.accumulator.
Status register_core_operators(Registry& registry);

// A [rows, width] f32 tensor that lives across ticks, plus a count of accumulate calls.
class AccumulatorResource : public Resource {
 public:
  Status open(const ResourceContext& ctx) override;
  Status save_state(StateDict& out) const override;
  Status load_state(const StateDict& in) override;
  Tensor& value() { return value_; }
  int64_t& count() { return count_; }

 private:
  Tensor value_;
  int64_t count_ = 0;
};

}  // namespace mf
