// Run by plugin_install_test.cmake (not on its own): loads the out-of-tree example plugin built
// against an installed marlflow, from MF_EXAMPLE_PLUGIN (a file) and by name through
// MARLFLOW_PLUGIN_PATH, and runs its operator once.
#include <gtest/gtest.h>

#include <cstdlib>
#include <string>

#include "graph/plugin_loader.h"

namespace mf {
namespace {

void check_runs(const Registry& registry) {
  auto entry = registry.acquire_operator("example.epsilon_greedy");
  ASSERT_NE(entry, nullptr);
  auto made = entry->factory();
  ASSERT_TRUE(made.ok()) << made.status().message();
  std::unique_ptr<Operator> op = std::move(made).value();

  nlohmann::json params = {{"epsilon", 0.0}};
  Value q;
  q.kind = ValueKind::kTensor;
  q.tensor.resize(DType::kF32, Shape{2, 3});
  const float values[6] = {0.1f, 0.9f, 0.2f, 3.0f, -1.0f, 2.0f};
  for (int i = 0; i < 6; ++i) q.tensor.f32()[i] = values[i];
  std::vector<Value> outputs(1);
  outputs[0].kind = ValueKind::kTensor;
  outputs[0].tensor.resize(DType::kI32, Shape{2});
  NodeBinding b;
  b.node_id = "act";
  b.graph_name = "step";
  b.contract = &entry->contract;
  b.params = &params;
  b.inputs = {&q};
  b.outputs = &outputs;
  b.static_output_shapes = {Shape{2}};
  b.static_output_known = {true};
  b.total_rows = 2;
  TickInfo tick;
  OpenContext octx(&b, &tick);
  ASSERT_TRUE(op->open(octx).ok());
  ProcessContext pctx(&b, &tick, RowRange{0, 2, 0});
  ASSERT_TRUE(op->process(pctx).ok());
  EXPECT_EQ(outputs[0].tensor.i32()[0], 1);
  EXPECT_EQ(outputs[0].tensor.i32()[1], 0);
}

TEST(ExamplePlugin, LoadsFromFileBuiltAgainstInstalledMarlflow) {
  const char* file = std::getenv("MF_EXAMPLE_PLUGIN");
  ASSERT_NE(file, nullptr) << "run through plugin_install_test.cmake";
  Registry registry;
  PluginLoader loader(registry);
  auto p = loader.load_file(file);
  ASSERT_TRUE(p.ok()) << p.status().message();
  EXPECT_EQ(p.value()->name, "example");
  EXPECT_EQ(p.value()->version, "0.1.0");
  EXPECT_EQ(p.value()->build_id, host_plugin_build_id());
  check_runs(registry);
}

TEST(ExamplePlugin, LoadsByNameFromInstalledPluginDirectory) {
  ASSERT_NE(std::getenv("MARLFLOW_PLUGIN_PATH"), nullptr);
  Registry registry;
  PluginLoader loader(registry);
  auto p = loader.load("example");
  ASSERT_TRUE(p.ok()) << p.status().message();
  EXPECT_NE(p.value()->path.find("/lib/marlflow/plugins/"), std::string::npos) << p.value()->path;
  check_runs(registry);
}

}  // namespace
}  // namespace mf
