// Which SIMD target the dispatched kernels run on, and restricting them to a lesser one (for
// benchmarks and the cross-target determinism tests). They are the nn kernels (GEMM, exp) and the
// environment's step and observe loops (operators/env/step_kernels.cc), all dispatched through
// Highway's one process-wide target mask. The kernels pick the best target the CPU supports at
// first use; every target computes the same bits (gemm_kernels.cc says how).
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "base/status.h"

namespace mf::nn::simd {

// Highway's name of the target the kernels use now: "AVX3_DL", "AVX3" (AVX-512), "AVX2", "SSE4"
// (no hardware FMA: a scalar loop with std::fma) ...
std::string target();

// The targets compiled in and supported by this CPU, best first (whatever use() restricted).
std::vector<std::string> available();

// Restricts the kernels to the named target (case-insensitive, one of available()); "best"
// lifts the restriction. Process-wide: call it before kernels run, not while they do.
Status use(std::string_view name);

// "AVX3_DL (available: AVX3_DL, AVX3, AVX2, SSE4)", for --version and manifests.
std::string describe();

}  // namespace mf::nn::simd
