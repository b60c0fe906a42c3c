// The in-memory pipeline `marlflow bench executor` and bench/executor_bench.cc run (compiled into
// both, linked into no library).
#pragma once

#include <nlohmann/json.hpp>

namespace mf::bench {

// Graph "bench": one core.constant [1, 1] feeding three independent chains of three core.scale
// nodes (10 nodes); the per-run work is negligible, so time per run is executor overhead.
nlohmann::json executor_bench_pipeline(int threads);

}  // namespace mf::bench
