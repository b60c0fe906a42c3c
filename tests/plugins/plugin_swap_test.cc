// Hot swap of plugins inside one running process (graph/plugin_swap.h, PluginLoader::hot_swap).
#include "graph/plugin_swap.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "graph/plugin_loader.h"
#include "tests/plugins/mini_graph.h"

namespace mf {
namespace {

namespace fs = std::filesystem;

std::string plugin_path(const std::string& file_stem) {
  return fs::canonical(std::string(MF_TEST_PLUGIN_DIR) + "/" + plugin_file_name(file_stem))
      .string();
}

bool contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}

StateDict state_of(const NodeSlot& s) {
  StateDict d;
  EXPECT_TRUE(s.op->save_state(d).ok());
  return d;
}

// A temporary directory removed at the end of the test.
struct TempDir {
  TempDir() {
    std::string templ = (fs::temp_directory_path() / "mf_swap_test_XXXXXX").string();
    path = mkdtemp(templ.data());
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  std::string path;
};

class HotSwapTest : public ::testing::Test {
 protected:
  HotSwapTest() : loader_(registry_) { loader_.set_search_path({MF_TEST_PLUGIN_DIR}); }
  void SetUp() override { ASSERT_TRUE(loader_.load("test_alpha").ok()); }
  void run_ticks(test::MiniGraph& g, int n) {
    for (int i = 0; i < n; ++i) ASSERT_TRUE(g.run().ok());
  }
  Registry registry_;
  PluginLoader loader_;
};

TEST_F(HotSwapTest, SwapsAlgorithmPluginMidRunCarryingState) {
  test::MiniGraph g(3);
  ASSERT_TRUE(g.add_node(registry_, "scale", "test_alpha.scale").ok());
  run_ticks(g, 3);
  EXPECT_EQ(g.run().value(), (std::vector<float>{2, 4, 6}));  // alpha: 2x

  SwapTarget t = g.target();
  auto r = loader_.hot_swap("test_alpha", "test_beta", t, g.tick());
  ASSERT_TRUE(r.ok()) << r.status().message();
  ASSERT_EQ(r.value().nodes.size(), 1u);
  EXPECT_EQ(r.value().nodes[0], "step/scale: test_alpha.scale -> test_beta.scale");
  EXPECT_EQ(g.node(0).slot.entry->owner, loader_.find_loaded("test_beta"));
  EXPECT_EQ(g.node(0).binding.contract, &g.node(0).slot.entry->contract);

  // Beta's arithmetic with alpha's learned factor (2, not beta's default 3) and call count.
  EXPECT_EQ(g.run().value(), (std::vector<float>{1002, 1004, 1006}));
  StateDict s = state_of(g.node(0).slot);
  EXPECT_EQ(s.ints.at("calls"), 5);
  EXPECT_EQ(s.scalars.at("factor"), 2.0);
  // Alpha stays loaded; nothing of it is in use any more.
  EXPECT_NE(loader_.find_loaded("test_alpha"), nullptr);
  EXPECT_EQ(loader_.live_uses("test_alpha"), 0);
  EXPECT_EQ(loader_.live_uses("test_beta"), 1);
}

TEST_F(HotSwapTest, SwapsToRebuiltLibraryAtNewPath) {
  const LoadedPlugin* v1 = loader_.find_loaded("test_alpha");
  test::MiniGraph g(2);
  ASSERT_TRUE(g.add_node(registry_, "scale", "test_alpha.scale").ok());
  run_ticks(g, 2);

  TempDir dir;  // the "rebuilt" library, copied under a new name
  std::string rebuilt = dir.path + "/alpha_rebuilt.so";
  fs::copy_file(plugin_path("test_alpha_v2"), rebuilt);
  SwapTarget t = g.target();
  auto r = loader_.hot_swap("test_alpha", rebuilt, t, g.tick());
  ASSERT_TRUE(r.ok()) << r.status().message();

  const LoadedPlugin* v2 = loader_.find_loaded("test_alpha");
  ASSERT_NE(v2, nullptr);
  EXPECT_NE(v2, v1);
  EXPECT_EQ(v2->version, "2.0.0");
  EXPECT_EQ(v2->path, fs::canonical(rebuilt).string());
  EXPECT_TRUE(v1->retired);
  EXPECT_NE(v2->handle, v1->handle);
  EXPECT_EQ(registry_.find_operator("test_alpha.scale")->owner, v2);
  EXPECT_EQ(registry_.find_operator("test_alpha.shift")->owner, v2);
  EXPECT_EQ(registry_.find_resource("test_alpha.gain")->owner, v2);
  EXPECT_EQ(g.node(0).slot.entry->owner, v2);

  EXPECT_EQ(g.run().value(), (std::vector<float>{2.5f, 4.5f}));  // v2 adds 0.5
  EXPECT_EQ(state_of(g.node(0).slot).ints.at("calls"), 3);
  EXPECT_EQ(loader_.live_uses("test_alpha"), 1);
  EXPECT_EQ(registry_.live_uses(v1), 0);
}

TEST_F(HotSwapTest, ReloadingTheSamePathGoesThroughAFreshCopy) {
  const LoadedPlugin* v1 = loader_.find_loaded("test_alpha");
  test::MiniGraph g(2);
  ASSERT_TRUE(g.add_node(registry_, "scale", "test_alpha.scale").ok());
  run_ticks(g, 1);
  SwapTarget t = g.target();
  auto r = loader_.hot_swap("test_alpha", v1->path, t, g.tick());
  ASSERT_TRUE(r.ok()) << r.status().message();
  const LoadedPlugin* again = loader_.find_loaded("test_alpha");
  ASSERT_NE(again, v1);
  EXPECT_EQ(again->requested, v1->path);
  EXPECT_NE(again->path, v1->path);
  EXPECT_TRUE(contains(again->path, "marlflow-plugin-")) << again->path;
  EXPECT_NE(again->handle, v1->handle);   // a second mapping, not the cached one
  EXPECT_FALSE(fs::exists(again->path));  // the copy is unlinked; the mapping stays
  EXPECT_EQ(g.run().value(), (std::vector<float>{2, 4}));
  EXPECT_EQ(state_of(g.node(0).slot).ints.at("calls"), 2);
}

TEST_F(HotSwapTest, IncompatibleContractKeepsOldOperatorsAndSaysWhy) {
  test::MiniGraph g(2);
  ASSERT_TRUE(g.add_node(registry_, "scale", "test_alpha.scale").ok());
  ASSERT_TRUE(g.add_node(registry_, "shift", "test_alpha.shift").ok());
  run_ticks(g, 2);
  Operator* before = g.node(0).slot.op.get();

  SwapTarget t = g.target();
  auto r = loader_.hot_swap("test_alpha", "test_beta", t, g.tick());
  ASSERT_FALSE(r.ok());
  const std::string m = r.status().message();
  EXPECT_TRUE(contains(m, "node 'step/shift'")) << m;
  EXPECT_TRUE(contains(m, "'test_beta.shift' cannot replace 'test_alpha.shift'")) << m;
  EXPECT_TRUE(contains(m, "output port 0 'y' has shape [N] vs [N, 2]")) << m;
  EXPECT_TRUE(contains(m, "old operators keep running")) << m;

  // Both nodes (also the compatible one) still run alpha, with their state.
  EXPECT_EQ(g.node(0).slot.op.get(), before);
  EXPECT_EQ(g.node(0).slot.entry->contract.name, "test_alpha.scale");
  EXPECT_EQ(g.node(0).binding.contract, &g.node(0).slot.entry->contract);
  EXPECT_EQ(g.run().value(), (std::vector<float>{3, 5}));  // 2x + 1
  EXPECT_EQ(state_of(g.node(0).slot).ints.at("calls"), 3);
  // The library that failed to take over is withdrawn again.
  EXPECT_EQ(registry_.find_operator("test_beta.scale"), nullptr);
  EXPECT_EQ(loader_.find_loaded("test_beta"), nullptr);
  EXPECT_NE(registry_.find_operator("test_alpha.shift"), nullptr);
}

TEST_F(HotSwapTest, FailedRebuildSwapRepublishesTheOldLibrary) {
  const LoadedPlugin* v1 = loader_.find_loaded("test_alpha");
  test::MiniGraph g(2);
  // The slot's recorded parameters lack "gain" (dropped after the open, which reads it): the
  // replacement's contract needs it.
  ASSERT_TRUE(g.add_resource(registry_, "gain", "test_alpha.gain", {{"gain", 1.0}}).ok());
  g.resource(0).params.erase("gain");
  ASSERT_TRUE(g.add_node(registry_, "apply", "test_alpha.apply_gain", 0).ok());
  TempDir dir;
  std::string rebuilt = dir.path + "/alpha_v2.so";
  fs::copy_file(plugin_path("test_alpha_v2"), rebuilt);
  SwapTarget t = g.target();
  auto r = loader_.hot_swap("test_alpha", rebuilt, t, g.tick());
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(contains(r.status().message(), "parameter 'gain'")) << r.status().message();
  EXPECT_TRUE(contains(r.status().message(), "version '2.0.0'")) << r.status().message();
  EXPECT_EQ(loader_.find_loaded("test_alpha"), v1);
  EXPECT_FALSE(v1->retired);
  EXPECT_EQ(registry_.find_operator("test_alpha.scale")->owner, v1);
  EXPECT_EQ(registry_.find_resource("test_alpha.gain")->owner, v1);
  EXPECT_TRUE(g.run().ok());
}

TEST_F(HotSwapTest, SwapsResourceAndTheNodesBoundToIt) {
  test::MiniGraph g(2);
  ASSERT_TRUE(g.add_resource(registry_, "gain", "test_alpha.gain", {{"gain", 1.5}}).ok());
  ASSERT_TRUE(g.add_node(registry_, "apply", "test_alpha.apply_gain", 0).ok());
  run_ticks(g, 2);
  EXPECT_EQ(g.run().value(), (std::vector<float>{1.5f, 3.0f}));

  SwapTarget t = g.target();
  auto r = loader_.hot_swap("test_alpha", "test_beta", t, g.tick());
  ASSERT_TRUE(r.ok()) << r.status().message();
  ASSERT_EQ(r.value().resources.size(), 1u);
  EXPECT_EQ(r.value().resources[0], "gain: test_alpha.gain -> test_beta.gain");
  EXPECT_EQ(g.resource(0).slot.context.type_key, "test_beta.gain");
  EXPECT_EQ(g.node(0).binding.resources[0], g.resource(0).slot.resource.get());
  EXPECT_EQ(g.run().value(), (std::vector<float>{1001.5f, 1003.0f}));
  StateDict s;
  ASSERT_TRUE(g.resource(0).slot.resource->save_state(s).ok());
  EXPECT_EQ(s.ints.at("ticks"), 4);
  EXPECT_EQ(s.scalars.at("gain"), 1.5);
}

TEST(SwapNodes, ReBindsUnmappedNodeOfASwappedResource) {
  // swap_nodes over a hand-made lookup: only the resource maps; the node keeps its operator
  // but gets a fresh instance opened against the new resource.
  Registry reg;
  PluginLoader loader(reg);
  loader.set_search_path({MF_TEST_PLUGIN_DIR});
  ASSERT_TRUE(loader.load("test_alpha").ok());
  ASSERT_TRUE(loader.load("test_beta").ok());
  test::MiniGraph g(2);
  ASSERT_TRUE(g.add_resource(reg, "gain", "test_alpha.gain", {{"gain", 2.0}}).ok());
  ASSERT_TRUE(g.add_node(reg, "apply", "test_alpha.apply_gain", 0).ok());
  Operator* before = g.node(0).slot.op.get();
  NameMap only_resource = [](std::string_view n) -> std::string {
    return n == "test_alpha.gain" ? "test_alpha.gain" : "";
  };
  SwapTarget t = g.target();
  auto r = swap_nodes(t, only_resource, registry_operator_lookup(reg),
                      registry_resource_lookup(reg), g.tick());
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_NE(g.node(0).slot.op.get(), before);
  EXPECT_EQ(g.node(0).slot.entry->contract.name, "test_alpha.apply_gain");
  EXPECT_EQ(g.run().value(), (std::vector<float>{2, 4}));
}

TEST(CheckOperatorCompatible, NamesTheFirstMismatch) {
  OperatorContract a;
  a.name = "a.op";
  a.inputs = {{"x", "tensor.f32", {"N"}, "", false}};
  a.outputs = {{"y", "tensor.f32", {"N"}, "", false}};
  OperatorContract b = a;
  b.name = "b.op";
  nlohmann::json params = nlohmann::json::object();
  EXPECT_TRUE(check_operator_compatible(a, b, &params, prefix_name_map("a", "b")).ok());

  b.inputs[0].type_key = "tensor.i32";
  Status s = check_operator_compatible(a, b, &params, prefix_name_map("a", "b"));
  EXPECT_TRUE(contains(s.message(), "input port 0 'x' has type tensor.f32 vs tensor.i32"))
      << s.message();

  b = a;
  b.name = "b.op";
  b.shardable = true;
  EXPECT_TRUE(contains(check_operator_compatible(a, b, &params, nullptr).message(), "shardable"));

  b = a;
  b.name = "b.op";
  ParamSpec p;
  p.name = "lr";
  p.kind = ParamKind::kFloat;
  p.default_value = 0.1;
  b.params = {p};
  EXPECT_TRUE(
      contains(check_operator_compatible(a, b, &params, nullptr).message(), "parameter 'lr'"));
  params["lr"] = 0.01;
  EXPECT_TRUE(check_operator_compatible(a, b, &params, nullptr).ok());

  a.resources = {{"model", "a.model", Access::kRead, ""}};
  b.resources = {{"model", "b.model", Access::kRead, ""}};
  EXPECT_TRUE(check_operator_compatible(a, b, &params, prefix_name_map("a", "b")).ok());
  EXPECT_FALSE(check_operator_compatible(a, b, &params, prefix_name_map("a", "c")).ok());
  b.resources[0].access = Access::kWrite;
  EXPECT_TRUE(
      contains(check_operator_compatible(a, b, &params, prefix_name_map("a", "b")).message(),
               "access read vs write"));
}

TEST(PrefixNameMap, MapsOnlyNamesWithThePrefix) {
  NameMap m = prefix_name_map("mappo", "ippo");
  EXPECT_EQ(m("mappo.act"), "ippo.act");
  EXPECT_EQ(m("mappox.act"), "");
  EXPECT_EQ(m("env.step"), "");
  EXPECT_EQ(m("mappo."), "");
}

}  // namespace
}  // namespace mf
