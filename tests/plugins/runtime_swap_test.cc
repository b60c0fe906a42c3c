// Hot swap inside a running pipeline: Runtime::swap_with + PluginLoader::hot_swap, on the TBB
// executor, at tick boundaries. State crosses every swap; a refused swap leaves the old
// operators running.
#include <gtest/gtest.h>
#include <stdlib.h>

#include <filesystem>
#include <string>
#include <vector>

#include "graph/diagnostic.h"
#include "graph/pipeline.h"
#include "graph/plugin_loader.h"
#include "graph/runtime.h"

namespace mf {
namespace {

namespace fs = std::filesystem;

nlohmann::json swap_pipeline(bool with_shift) {
  nlohmann::json j = nlohmann::json::parse(R"({
    "pipeline": "runtime_swap", "schema": 1, "seed": 1, "threads": 2,
    "plugins": ["test_alpha"],
    "graphs": {"step": [
      {"id": "src", "op": "test_alpha.source", "params": {"n": 3}},
      {"id": "scale", "op": "test_alpha.scale", "in": {"x": "src.y"}, "params": {"n": 3}}
    ]},
    "schedule": {"episodes": 1, "episode": [{"graph": "step", "repeat": 2}]}
  })");
  if (with_shift)
    j["graphs"]["step"].push_back({{"id", "shift"},
                                   {"op", "test_alpha.shift"},
                                   {"in", {{"x", "scale.y"}}},
                                   {"params", {{"n", 3}}}});
  return j;
}

std::vector<float> values(const Value* v) {
  return std::vector<float>(v->tensor.f32(), v->tensor.f32() + v->tensor.numel());
}

class RuntimeSwapTest : public ::testing::Test {
 protected:
  RuntimeSwapTest() : loader_(registry_) { loader_.set_search_path({MF_TEST_PLUGIN_DIR}); }

  std::unique_ptr<Runtime> make_runtime(bool with_shift) {
    LoadOptions options;
    options.load_plugin = loader_.pipeline_hook();
    LoadResult loaded = load_pipeline_json(swap_pipeline(with_shift), registry_, options);
    EXPECT_TRUE(loaded.ok()) << format_diagnostics(loaded.diagnostics);
    if (!loaded.ok()) return nullptr;
    auto rt = Runtime::create(loaded.pipeline);  // TBB executor, 2 threads
    EXPECT_TRUE(rt.ok()) << rt.status().message();
    return rt.ok() ? std::move(rt.value()) : nullptr;
  }

  Result<SwapReport> swap(Runtime& rt, const std::string& from, const std::string& to) {
    return rt.swap_with([&](SwapTarget& target, const TickInfo& tick) {
      return loader_.hot_swap(from, to, target, tick);
    });
  }

  int64_t calls(const Runtime& rt) {
    StateDict state;
    EXPECT_TRUE(rt.save_state(state).ok());
    return state.ints.at("nodes.step.scale.calls");
  }

  Registry registry_;
  PluginLoader loader_;
};

TEST_F(RuntimeSwapTest, SwapsARebuiltCopyThenAnotherPluginMidRunCarryingState) {
  std::unique_ptr<Runtime> rt = make_runtime(false);
  ASSERT_NE(rt, nullptr);
  ASSERT_TRUE(rt->run_ticks("step", 2).ok());
  EXPECT_EQ(values(rt->output("step", "scale", "y")), (std::vector<float>{2, 4, 6}));  // alpha

  // A rebuilt alpha (v2: adds 0.5), at a path the dynamic loader has never seen.
  std::string templ = (fs::temp_directory_path() / "mf_runtime_swap_XXXXXX").string();
  ASSERT_NE(mkdtemp(templ.data()), nullptr);
  const std::string rebuilt = templ + "/alpha_rebuilt.so";
  fs::copy_file(std::string(MF_TEST_PLUGIN_DIR) + "/libmf_plugin_test_alpha_v2.so", rebuilt);
  auto to_v2 = swap(*rt, "test_alpha", rebuilt);
  ASSERT_TRUE(to_v2.ok()) << to_v2.status().message();
  ASSERT_TRUE(rt->run_ticks("step", 1).ok());
  EXPECT_EQ(values(rt->output("step", "scale", "y")), (std::vector<float>{2.5f, 4.5f, 6.5f}));
  EXPECT_EQ(calls(*rt), 3);
  ASSERT_NE(loader_.find_loaded("test_alpha"), nullptr);
  EXPECT_EQ(loader_.find_loaded("test_alpha")->version, "2.0.0");
  fs::remove_all(templ);

  // Another algorithm plugin behind the same nodes.
  auto to_beta = swap(*rt, "test_alpha", "test_beta");
  ASSERT_TRUE(to_beta.ok()) << to_beta.status().message();
  ASSERT_EQ(to_beta.value().nodes.size(), 2u);  // source and scale
  ASSERT_TRUE(rt->run_ticks("step", 1).ok());
  // Beta's arithmetic (+1000) with alpha's factor 2 carried across; the call count too.
  EXPECT_EQ(values(rt->output("step", "scale", "y")), (std::vector<float>{1002, 1004, 1006}));
  EXPECT_EQ(calls(*rt), 4);
}

TEST_F(RuntimeSwapTest, IncompatibleSwapKeepsTheOldOperatorsRunning) {
  // test_beta.shift has output shape [N, 2] where test_alpha.shift has [N]: refused.
  std::unique_ptr<Runtime> rt = make_runtime(true);
  ASSERT_NE(rt, nullptr);
  ASSERT_TRUE(rt->run_ticks("step", 1).ok());
  auto r = swap(*rt, "test_alpha", "test_beta");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("shift"), std::string::npos) << r.status().message();
  ASSERT_TRUE(rt->run_ticks("step", 1).ok());
  EXPECT_EQ(values(rt->output("step", "shift", "y")), (std::vector<float>{3, 5, 7}));  // alpha
  EXPECT_EQ(calls(*rt), 2);
}

}  // namespace
}  // namespace mf
