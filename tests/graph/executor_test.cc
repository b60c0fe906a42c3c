// Executors: determinism across thread counts, real concurrency, failure, delayed edges, traces.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <thread>

#include "base/happens_before.h"
#include "graph/contract_builder.h"
#include "graph/runtime.h"
#include "graph/testing/harness.h"

namespace mf {
namespace {

using nlohmann::json;

std::unique_ptr<Runtime> make_runtime(const json& j, ExecutorKind kind, int threads,
                                      bool trace = false) {
  LoadOptions lo;
  lo.threads = threads;
  auto r = load_pipeline_json(j, testing::test_registry(), lo);
  EXPECT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
  if (!r.ok()) return nullptr;
  RuntimeOptions opt;
  opt.executor = kind;
  opt.trace = trace;
  auto rt = Runtime::create(r.pipeline, opt);
  EXPECT_TRUE(rt.ok()) << rt.status().message();
  return rt.ok() ? std::move(rt.value()) : nullptr;
}

// 1000 rows with blocks of 64: 16 blocks, the last one partial.
json sharded_pipeline() {
  return json{
      {"block_rows", 64},
      {"resources",
       {{"acc", {{"type", "core.accumulator"}, {"params", {{"rows", 1000}, {"width", 3}}}}}}},
      {"graphs",
       {{"step",
         {{{"id", "noise"}, {"op", "core.noise"}, {"params", {{"rows", 1000}, {"width", 3}}}},
          {{"id", "scaled"},
           {"op", "core.scale"},
           {"in", {{"x", "noise.out"}}},
           {"params", {{"factor", 3.0}}}},
          {{"id", "other"},
           {"op", "core.noise"},
           {"params", {{"rows", 1000}, {"width", 3}, {"stream", "b"}}}},
          {{"id", "sum"}, {"op", "core.add"}, {"in", {{"a", "scaled.y"}, {"b", "other.out"}}}},
          {{"id", "store"}, {"op", "core.accumulate"}, {"in", {{"x", "sum.sum"}}}},
          {{"id", "total"}, {"op", "core.sum_rows"}, {"in", {{"x", "sum.sum"}}}}}},
        {"report",
         {{{"id", "read"}, {"op", "core.read_accumulator"}},
          {{"id", "total"}, {"op", "core.sum_rows"}, {"in", {{"x", "read.value"}}}}}}}},
      {"schedule",
       {{"episodes", 3},
        {"episode", {{{"graph", "step"}, {"repeat", 7}}}},
        {"every", {{{"episodes", 2}, {"run", {"report"}}}}}}}};
}

TEST(Executor, ResultsAreBitwiseIdenticalForOneAndTwoThreads) {
  testing::RunSpec spec;
  spec.taps = {"step/total.sum", "step/sum.sum", "report/total.sum"};
  spec.threads = 1;
  auto one = testing::run_and_tap(sharded_pipeline(), spec);
  ASSERT_TRUE(one.ok()) << one.status().message();
  spec.threads = 2;
  auto two = testing::run_and_tap(sharded_pipeline(), spec);
  ASSERT_TRUE(two.ok()) << two.status().message();
  spec.executor = ExecutorKind::kSerial;
  auto serial = testing::run_and_tap(sharded_pipeline(), spec);
  ASSERT_TRUE(serial.ok());
  EXPECT_EQ(testing::compare_taps(one.value(), two.value()), "");
  EXPECT_EQ(testing::compare_taps(one.value(), serial.value()), "");
  EXPECT_EQ(one.value().size(), 9u);
  // Not all zero: the comparison is not vacuous.
  EXPECT_GT(one.value().at("step/total.sum@2").tensor.f32()[0], 1.0f);
}

TEST(Executor, ShardedSumMatchesSerialSumInBlockOrder) {
  auto rt = make_runtime(sharded_pipeline(), ExecutorKind::kTbb, 2);
  ASSERT_TRUE(rt);
  ASSERT_TRUE(rt->run_graph("step", 0, 0).ok());
  const Tensor& x = rt->output("step", "sum", "sum")->tensor;
  const Tensor& s = rt->output("step", "total", "sum")->tensor;
  for (int c = 0; c < 3; ++c) {
    double ref = 0.0;
    for (int64_t b = 0; b * 64 < 1000; ++b) {
      double part = 0.0;
      for (int64_t r = b * 64; r < std::min<int64_t>(1000, (b + 1) * 64); ++r)
        part += x.f32()[r * 3 + c];
      ref += part;
    }
    EXPECT_EQ(s.f32()[c], static_cast<float>(ref));
  }
}

json probe_pipeline(double timeout) {
  return json{{"resources", {{"rendezvous", {{"type", "testing.rendezvous"}}}}},
              {"graphs",
               {{"main",
                 {{{"id", "p0"},
                   {"op", "testing.probe"},
                   {"params", {{"party", 0}, {"timeout_s", timeout}}}},
                  {{"id", "p1"},
                   {"op", "testing.probe"},
                   {"params", {{"party", 1}, {"timeout_s", timeout}}}}}}}}};
}

TEST(Executor, IndependentNodesOverlapOnTwoThreads) {
  auto rt = make_runtime(probe_pipeline(10.0), ExecutorKind::kTbb, 2);
  ASSERT_TRUE(rt);
  for (int i = 0; i < 3; ++i) {
    Status st = rt->run_graph("main", 0, i);
    ASSERT_TRUE(st.ok()) << st.message();
  }
  EXPECT_EQ(rt->output("main", "p0", "done")->scalar, 3.0);
}

TEST(Executor, ProbeFailsOnASerialSchedule) {
  auto rt = make_runtime(probe_pipeline(0.2), ExecutorKind::kSerial, 1);
  ASSERT_TRUE(rt);
  Status st = rt->run_graph("main", 0, 0);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.message().find("no overlap"), std::string::npos) << st.message();
}

json failing_pipeline() {
  return json{{"graphs",
               {{"main",
                 {{{"id", "c"}, {"op", "core.constant"}},
                  {{"id", "bad"},
                   {"op", "testing.fail"},
                   {"in", {{"x", "c.out"}}},
                   {"params", {{"at_tick", 2}, {"message", "boom"}}}},
                  {{"id", "after"}, {"op", "core.copy"}, {"in", {{"x", "bad.y"}}}}}}}}};
}

TEST(Executor, FailingNodeCancelsRunAndIsPrefixed) {
  for (ExecutorKind kind : {ExecutorKind::kTbb, ExecutorKind::kSerial}) {
    auto rt = make_runtime(failing_pipeline(), kind, 2);
    ASSERT_TRUE(rt);
    ASSERT_TRUE(rt->run_graph("main", 0, 0).ok());
    ASSERT_TRUE(rt->run_graph("main", 0, 1).ok());
    Status st = rt->run_graph("main", 0, 2);
    ASSERT_FALSE(st.ok());
    EXPECT_EQ(st.message(), "graph 'main' tick 2: node 'bad' (testing.fail): boom");
    const int g = rt->pipeline().graph_index("main");
    // The downstream node did not run in the failed tick.
    EXPECT_EQ(rt->graph(g).stats(2).calls, 2);
    // The graph is reusable after an error.
    Status again = rt->run_graph("main", 0, 3);
    EXPECT_FALSE(again.ok());
    EXPECT_EQ(rt->graph(g).stats(1).calls, 4);
  }
}

TEST(Executor, FailureInOpenNamesTheNode) {
  json j = failing_pipeline();
  j["graphs"]["main"][1]["params"]["in_open"] = true;
  auto r = load_pipeline_json(j, testing::test_registry());
  ASSERT_TRUE(r.ok());
  auto rt = Runtime::create(r.pipeline);
  ASSERT_FALSE(rt.ok());
  EXPECT_NE(rt.status().message().find("node 'bad' (testing.fail): boom"), std::string::npos);
}

// Issue 13 row 5: an output too large for memory segfaulted (the aligned allocation's failure
// was never checked); opening fails naming graph, node and output.
TEST(Executor, OutputThatCannotBeAllocatedFailsTheOpenNamingTheNode) {
  json j = {{"graphs",
             {{"main",
               {{{"id", "c"},
                 {"op", "core.constant"},
                 {"params", {{"rows", int64_t{1} << 58}, {"width", 1}}}}}}}}};  // 1 EiB
  auto r = load_pipeline_json(j, testing::test_registry());  // no memory limit set
  ASSERT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
  auto rt = Runtime::create(r.pipeline);
  ASSERT_FALSE(rt.ok());
  EXPECT_NE(rt.status().message().find("opening graph 'main': node 'c': output 'out': cannot "
                                       "allocate [288230376151711744, 1]"),
            std::string::npos)
      << rt.status().message();
}

TEST(Executor, DelayedEdgeReadsPreviousTickStartingFromZeros) {
  json j = {{"graphs",
             {{"main",
               {{{"id", "one"}, {"op", "core.constant"}, {"params", {{"value", 1.0}, {"rows", 3}}}},
                {{"id", "acc"},
                 {"op", "core.add"},
                 {"in", {{"a", "one.out"}, {"b", {{"from", "acc.sum"}, {"delay", 1}}}}}},
                {{"id", "prev"}, {"op", "core.copy"}, {"in", {{"x", "acc.sum"}}}}}}}}};
  for (ExecutorKind kind : {ExecutorKind::kTbb, ExecutorKind::kSerial}) {
    auto rt = make_runtime(j, kind, 2);
    ASSERT_TRUE(rt);
    for (int t = 1; t <= 5; ++t) {
      ASSERT_TRUE(rt->run_graph("main", 0, t - 1).ok());
      EXPECT_EQ(rt->output("main", "acc", "sum")->tensor.f32()[2], static_cast<float>(t));
    }
  }
}

TEST(Executor, ScheduleRunsRepeatAndEveryK) {
  auto rt = make_runtime(sharded_pipeline(), ExecutorKind::kTbb, 2);
  ASSERT_TRUE(rt);
  ASSERT_TRUE(rt->run_schedule().ok());
  EXPECT_EQ(rt->ticks(), 3 * 7 + 1);  // every 2 episodes: once in 3 episodes
  const int step = rt->pipeline().graph_index("step");
  EXPECT_EQ(rt->graph(step).stats(0).calls, 21);
}

TEST(Executor, ChromeTraceHasOneCompleteSlicePerNodeRun) {
  auto rt = make_runtime(sharded_pipeline(), ExecutorKind::kTbb, 2, true);
  ASSERT_TRUE(rt);
  ASSERT_TRUE(rt->run_ticks("step", 4).ok());
  json t = json::parse(rt->trace_json().dump());  // round-trips as valid JSON
  ASSERT_TRUE(t.contains("traceEvents"));
  int slices = 0;
  for (const auto& e : t["traceEvents"]) {
    if (e["ph"] != "X") continue;
    ++slices;
    EXPECT_TRUE(e["name"].is_string());
    EXPECT_TRUE(e["ts"].is_number());
    EXPECT_TRUE(e["dur"].is_number());
    EXPECT_TRUE(e["tid"].is_number_integer());
    EXPECT_TRUE(e["pid"].is_number_integer());
    EXPECT_GE(e["dur"].get<double>(), 0.0);
  }
  EXPECT_EQ(slices, 4 * 6);
}

TEST(Executor, StateDictRoundTripsResourcesAndOperators) {
  auto rt = make_runtime(sharded_pipeline(), ExecutorKind::kTbb, 2);
  ASSERT_TRUE(rt);
  ASSERT_TRUE(rt->run_ticks("step", 2).ok());
  StateDict d;
  ASSERT_TRUE(rt->save_state(d).ok());
  ASSERT_TRUE(d.tensors.count("resources.acc.value"));
  auto back = StateDict::from_json(json::parse(d.to_json().dump()));
  ASSERT_TRUE(back.ok());
  EXPECT_TRUE(back.value()
                  .tensors.at("resources.acc.value")
                  .bitwise_equal(d.tensors.at("resources.acc.value")));
  auto fresh = make_runtime(sharded_pipeline(), ExecutorKind::kTbb, 2);
  ASSERT_TRUE(fresh->load_state(back.value()).ok());
  StateDict d2;
  ASSERT_TRUE(fresh->save_state(d2).ok());
  EXPECT_EQ(d2.ints.at("resources.acc.count"), 2);
}

// Wrong on purpose: it says it is shardable, yet every block writes the same member. Under
// ThreadSanitizer the executor's happens-before annotations (base/happens_before.h) order this
// thread before the blocks and the blocks before the join, but never one block before another, so
// this race must be reported. Outside a TSan build the test is skipped.
class RacyBlocksOp : public Operator {
 public:
  static constexpr In kX = In::f32(0, "x", "R, W", "input");
  static constexpr Out kY = Out::f32(0, "y", "R, W", "copy of x");

  static OperatorContract contract() {
    return ContractBuilder("testing.racy_blocks", "Copies x; every block also writes one member.")
        .inputs({kX})
        .outputs({kY})
        .shardable();
  }
  Status open(OpenContext&) override { return Status(); }
  Status process(ProcessContext& ctx) override {
    const int64_t w = ctx.out(kY).row_size();
    for (int64_t i = ctx.rows().begin * w; i < ctx.rows().end * w; ++i)
      ctx.out(kY).f32()[i] = ctx.in(kX).f32()[i];
    std::this_thread::sleep_for(std::chrono::milliseconds(2));  // so that both threads take blocks
    last_block_ = ctx.rows().block;                             // the race
    return Status();
  }

 private:
  int64_t last_block_ = -1;
};

TEST(ExecutorUnderTsan, TwoBlocksWritingTheSameBytesAreReported) {
#ifndef MF_UNDER_TSAN
  GTEST_SKIP() << "only under ThreadSanitizer (the tsan preset)";
#else
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  const json racy = {
      {"block_rows", 64},
      {"graphs",
       {{"step",
         {{{"id", "noise"}, {"op", "core.noise"}, {"params", {{"rows", 1000}, {"width", 3}}}},
          {{"id", "racy"}, {"op", "testing.racy_blocks"}, {"in", {{"x", "noise.out"}}}}}}}},
      {"schedule", {{"episodes", 1}, {"episode", {{{"graph", "step"}, {"repeat", 2}}}}}}};
  // TSan's exit code (66) and its report; without the race the child would exit with 0.
  EXPECT_EXIT(
      {
        if (!testing::test_registry().add_operator<RacyBlocksOp>().ok()) std::exit(3);
        auto rt = make_runtime(racy, ExecutorKind::kTbb, 2);
        if (!rt || !rt->run_ticks("step", 2).ok()) std::exit(4);
        std::exit(0);
      },
      ::testing::ExitedWithCode(66), "ThreadSanitizer: data race");
#endif
}

}  // namespace
}  // namespace mf
