// Google Benchmark: one run of the 10-node executor benchmark graph per iteration.
#include <benchmark/benchmark.h>

#include "bench/executor_workload.h"
#include "graph/core/core_ops.h"
#include "graph/runtime.h"

namespace {

void run_bench(benchmark::State& state, mf::ExecutorKind kind) {
  const int threads = static_cast<int>(state.range(0));
  mf::Registry registry;
  if (!mf::register_core_operators(registry).ok()) {
    state.SkipWithError("core operators did not register");
    return;
  }
  auto r = mf::load_pipeline_json(mf::bench::executor_bench_pipeline(threads), registry);
  if (!r.ok()) {
    state.SkipWithError("invalid bench pipeline");
    return;
  }
  mf::RuntimeOptions opt;
  opt.executor = kind;
  auto rt = mf::Runtime::create(r.pipeline, opt);
  if (!rt.ok()) {
    state.SkipWithError(rt.status().message().c_str());
    return;
  }
  const int g = r.pipeline->graph_index("bench");
  int64_t step = 0;
  for (auto _ : state) {
    mf::Status st = rt.value()->run_graph(g, 0, step++);
    if (!st.ok()) state.SkipWithError(st.message().c_str());
  }
  // iterations * 10 node runs, in units of 1e-6, as an inverted rate: microseconds per node run.
  state.counters["us_per_node_run"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * 10.0 * 1e-6,
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

void BM_ExecutorTbb(benchmark::State& s) {
  run_bench(s, mf::ExecutorKind::kTbb);
}
void BM_ExecutorSerial(benchmark::State& s) {
  run_bench(s, mf::ExecutorKind::kSerial);
}

BENCHMARK(BM_ExecutorTbb)->Arg(1)->Arg(2)->UseRealTime();
BENCHMARK(BM_ExecutorSerial)->Arg(1)->UseRealTime();

}  // namespace
