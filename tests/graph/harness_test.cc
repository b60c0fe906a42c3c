// The test harness itself: one operator in a real plan, node replacement.
#include "graph/testing/harness.h"

#include <gtest/gtest.h>

namespace mf {
namespace {

TEST(OperatorHarness, RunsOneOperatorWithFedInputs) {
  Tensor a(DType::kF32, Shape{5, 2}), b(DType::kF32, Shape{5, 2});
  for (int i = 0; i < 10; ++i) {
    a.f32()[i] = static_cast<float>(i);
    b.f32()[i] = 100.0f;
  }
  testing::OperatorHarness h("core.add");
  h.input("a", a).input("b", b).block_rows(2).threads(2);
  Status st = h.run();
  ASSERT_TRUE(st.ok()) << st.message();
  EXPECT_EQ(h.output("sum").shape(), (Shape{5, 2}));
  EXPECT_EQ(h.output("sum").f32()[9], 109.0f);
  a.f32()[9] = 1.0f;
  h.set_input("a", a);
  ASSERT_TRUE(h.run().ok());
  EXPECT_EQ(h.output("sum").f32()[9], 101.0f);
}

TEST(OperatorHarness, DeclaresResourcesForSlots) {
  Tensor x(DType::kF32, Shape{2, 1});
  x.f32()[0] = 1.5f;
  testing::OperatorHarness h("core.accumulate");
  h.input("x", x).resource("acc", "core.accumulator", {{"rows", 2}, {"width", 1}});
  ASSERT_TRUE(h.run(4).ok());
  auto* acc = h.runtime().resource("acc");
  ASSERT_NE(acc, nullptr);
  StateDict d;
  ASSERT_TRUE(acc->save_state(d).ok());
  EXPECT_EQ(d.tensors.at("value").f32()[0], 6.0f);
}

TEST(OperatorHarness, ReportsInvalidParametersAsDiagnostics) {
  testing::OperatorHarness h("core.constant", {{"rows", -3}});
  EXPECT_FALSE(h.build().ok());
  ASSERT_FALSE(h.diagnostics().empty());
  EXPECT_EQ(h.diagnostics()[0].pointer, "/graphs/main/0/params/rows");
}

TEST(PipelineHelpers, ReplaceNodeSwapsTheOperator) {
  auto j = testing::read_json_file(MF_SOURCE_DIR "/pipelines/demo.json");
  ASSERT_TRUE(j.has_value());
  ASSERT_TRUE(testing::replace_node(*j, "step", "noise", "core.constant",
                                    {{"rows", 1000}, {"width", 4}, {"value", 1.0}}));
  testing::RunSpec spec;
  spec.taps = {"step/total.sum"};
  spec.dir = MF_SOURCE_DIR "/pipelines";
  auto taps = testing::run_and_tap(*j, spec);
  ASSERT_TRUE(taps.ok()) << taps.status().message();
  // running = 2 * 1 per tick, summed over 1000 rows, after 50 steps in episode 0.
  EXPECT_EQ(taps.value().at("step/total.sum@0").tensor.f32()[0], 2.0f * 1000.0f * 50.0f);
}

}  // namespace
}  // namespace mf
