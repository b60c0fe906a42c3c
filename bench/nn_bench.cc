// MLP 18 -> 64 -> 64 -> 5 (ReLU, float32, one thread): BM_MlpStep = tape forward, cross-entropy,
// backward, Adam (batch rows); BM_MlpForward = the forward-only acting path.
// Reference: PyTorch 1.13 360 us (192 rows), 1,280 us (1,200 rows); see docs/performance.md.
// MF_SIMD=TARGET runs the kernels on a lesser SIMD target, as `marlflow --simd` does.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <iostream>

#include "bench/nn_workload.h"
#include "operators/nn/simd.h"

namespace {

void BM_MlpStep(benchmark::State& state) {
  mf::bench::MlpBenchProblem p(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    p.step();
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * state.range(0));
  state.counters["loss"] = p.last_loss();
}
BENCHMARK(BM_MlpStep)->ArgName("rows")->Arg(192)->Arg(1200)->Unit(benchmark::kMicrosecond);

void BM_MlpForward(benchmark::State& state) {
  mf::bench::MlpBenchProblem p(static_cast<int>(state.range(0)));
  for (auto _ : state) benchmark::DoNotOptimize(p.forward_only());
  state.SetItemsProcessed(state.iterations() * state.range(0));
}
BENCHMARK(BM_MlpForward)->ArgName("rows")->Arg(96)->Unit(benchmark::kMicrosecond);

}  // namespace

int main(int argc, char** argv) {
  if (const char* t = std::getenv("MF_SIMD")) {
    if (const mf::Status s = mf::nn::simd::use(t); !s.ok()) {
      std::cerr << "MF_SIMD: " << s.message() << "\n";
      return 1;
    }
  }
  benchmark::AddCustomContext("simd_target", mf::nn::simd::target());
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
