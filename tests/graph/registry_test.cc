// Registry: duplicates, nearest names, retire keeps live users alive.
#include <gtest/gtest.h>

#include "graph/core/core_ops.h"
#include "graph/pipeline.h"
#include "graph/runtime.h"

namespace mf {
namespace {

TEST(Registry, RefusesDuplicateOperators) {
  Registry reg;
  ASSERT_TRUE(register_core_operators(reg).ok());
  Status st = register_core_operators(reg);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.message().find("already registered"), std::string::npos);
}

TEST(Registry, RefusesMalformedContracts) {
  Registry reg;
  OperatorContract c;
  c.name = "nodomain";
  EXPECT_FALSE(
      reg.add_operator(c, [] { return Result<std::unique_ptr<Operator>>(Status::error("x")); })
          .ok());
  c.name = "x.bad_dim";
  c.outputs = {PortSpec{"y", "tensor.f32", {"2*"}, "", false}};
  EXPECT_FALSE(
      reg.add_operator(c, [] { return Result<std::unique_ptr<Operator>>(Status::error("x")); })
          .ok());
}

TEST(Registry, NearestNamesPreferSmallEdits) {
  Registry reg;
  ASSERT_TRUE(register_core_operators(reg).ok());
  auto n = reg.nearest_operator_names("core.scal", 2);
  ASSERT_FALSE(n.empty());
  EXPECT_EQ(n[0], "core.scale");
}

TEST(Registry, RetireWithdrawsButLiveGraphsKeepEntries) {
  Registry reg;
  PluginOwner owner{"p"};
  OperatorContract c;
  c.name = "p.noop";
  c.outputs = {PortSpec{"y", "tensor.f32", {"1"}, "", false}};
  struct Noop : Operator {
    Status open(OpenContext&) override { return Status(); }
    Status process(ProcessContext&) override { return Status(); }
  };
  ASSERT_TRUE(reg.add_operator(c, operator_factory_of<Noop>(), &owner).ok());
  auto r = load_pipeline_json({{"graphs", {{"g", {{{"id", "n"}, {"op", "p.noop"}}}}}}}, reg);
  ASSERT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
  auto rt = Runtime::create(r.pipeline);
  ASSERT_TRUE(rt.ok());
  EXPECT_EQ(reg.retire(&owner), 1);
  EXPECT_EQ(reg.find_operator("p.noop"), nullptr);
  EXPECT_GE(reg.live_uses(&owner), 1);
  EXPECT_TRUE(rt.value()->run_graph("g").ok());
  rt.value().reset();
  r.pipeline.reset();
  EXPECT_EQ(reg.live_uses(&owner), 0);
}

}  // namespace
}  // namespace mf
