// Plugins through pipelines: "plugins": [...] loads them via PluginLoader::pipeline_hook(), their
// operators run in a Runtime, and retiring the plugin leaves the running pipeline alone.
#include <gtest/gtest.h>

#include <string>

#include "graph/diagnostic.h"
#include "graph/pipeline.h"
#include "graph/plugin_loader.h"
#include "graph/runtime.h"

namespace mf {
namespace {

nlohmann::json smoke_pipeline(const std::string& plugin) {
  return nlohmann::json::parse(R"({
    "pipeline": "plugin_smoke", "schema": 1, "seed": 1, "threads": 1,
    "plugins": [")" + plugin + R"("],
    "graphs": {"step": [
      {"id": "src", "op": "test_alpha.source", "params": {"n": 3}},
      {"id": "scale", "op": "test_alpha.scale", "in": {"x": "src.y"}, "params": {"n": 3}}
    ]},
    "schedule": {"episodes": 1, "episode": [{"graph": "step", "repeat": 2}]}
  })");
}

std::vector<float> values(const Value* v) {
  return std::vector<float>(v->tensor.f32(), v->tensor.f32() + v->tensor.numel());
}

TEST(PluginPipeline, ListedPluginIsLoadedAndItsOperatorsRun) {
  Registry registry;
  PluginLoader loader(registry);
  loader.set_search_path({MF_TEST_PLUGIN_DIR});
  LoadOptions options;
  options.load_plugin = loader.pipeline_hook();
  LoadResult loaded = load_pipeline_json(smoke_pipeline("test_alpha"), registry, options);
  ASSERT_TRUE(loaded.ok()) << loaded.diagnostics.size() << " diagnostics, first: "
                           << (loaded.diagnostics.empty() ? ""
                                                          : format_diagnostics(loaded.diagnostics));
  ASSERT_NE(loader.find_loaded("test_alpha"), nullptr);

  RuntimeOptions ro;
  ro.executor = ExecutorKind::kSerial;
  auto rt = Runtime::create(loaded.pipeline, ro);
  ASSERT_TRUE(rt.ok()) << rt.status().message();
  ASSERT_TRUE(rt.value()->run_ticks("step", 2).ok());
  EXPECT_EQ(values(rt.value()->output("step", "scale", "y")), (std::vector<float>{2, 4, 6}));

  // Retired while the pipeline lives: gone from lookup, still running.
  EXPECT_GT(loader.live_uses("test_alpha"), 0);
  ASSERT_TRUE(loader.retire("test_alpha").ok());
  EXPECT_EQ(registry.find_operator("test_alpha.scale"), nullptr);
  ASSERT_TRUE(rt.value()->run_ticks("step", 1).ok());
  StateDict state;
  ASSERT_TRUE(rt.value()->save_state(state).ok());
  EXPECT_EQ(state.ints.at("nodes.step.scale.calls"), 3);

  // Once the runtime and the pipeline are gone, nothing uses the plugin any more.
  rt = Status::error("dropped");
  EXPECT_GT(loader.live_uses("test_alpha"), 0);  // the validated pipeline still holds entries
  loaded = LoadResult{};
  EXPECT_EQ(loader.live_uses("test_alpha"), 0);
}

TEST(PluginPipeline, UnloadablePluginIsADiagnosticNamingTheFile) {
  Registry registry;
  PluginLoader loader(registry);
  loader.set_search_path({MF_TEST_PLUGIN_DIR});
  LoadOptions options;
  options.load_plugin = loader.pipeline_hook();
  LoadResult loaded = load_pipeline_json(smoke_pipeline("test_bad_abi_major"), registry, options);
  ASSERT_FALSE(loaded.ok());
  std::string text = format_diagnostics(loaded.diagnostics);
  EXPECT_NE(text.find("libmf_plugin_test_bad_abi_major.so"), std::string::npos) << text;
  EXPECT_NE(text.find("/plugins/0"), std::string::npos) << text;
}

}  // namespace
}  // namespace mf
