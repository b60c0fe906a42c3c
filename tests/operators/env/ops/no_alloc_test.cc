// The step graph of the reference pipelines (observe -> act -> step -> shape -> values ->
// accumulate) allocates nothing per tick between episode boundaries (global operator new counts;
// own binary). Serial executor, so only the operators and the framework's run path are counted.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>

#include "graph/runtime.h"
#include "tests/operators/env/ops/ops_test_util.h"

namespace {
std::atomic<long> g_allocations{0};
}  // namespace

void* operator new(std::size_t size) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
  std::free(p);
}

namespace mf {
namespace {

TEST(StepGraph, MidEpisodeTicksDoNotAllocate) {
  for (const char* file : {"pipelines/random.json", "pipelines/oracle.json"}) {
    LoadOptions opt;
    Override o;
    ASSERT_TRUE(parse_override("resources.env.params.envs=10", &o));
    opt.sets.push_back(o);
    LoadResult r = load_pipeline_file(testing::source_path(file), testing::ops_registry(), opt);
    ASSERT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
    RuntimeOptions ro;
    ro.executor = ExecutorKind::kSerial;
    auto rt = Runtime::create(r.pipeline, ro);
    ASSERT_TRUE(rt.ok()) << rt.status().message();
    Runtime& run = *rt.value();
    ASSERT_TRUE(run.run_graph("curriculum", 0, 0).ok());
    ASSERT_TRUE(run.run_graph("reset", 0, 0).ok());
    ASSERT_TRUE(run.run_graph("step", 0, 0).ok());  // step 0: the oracle assigns
    const long before = g_allocations.load();
    for (int64_t t = 1; t < 74; ++t) ASSERT_TRUE(run.run_graph("step", 0, t).ok());
    EXPECT_EQ(g_allocations.load() - before, 0) << file;
  }
}

}  // namespace
}  // namespace mf
