// Loading, refusing and retiring plugins (graph/plugin_loader.h).
#include "graph/plugin_loader.h"

#include <dlfcn.h>
#include <gtest/gtest.h>
#include <stdlib.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <string>

#include "graph/plugin_api.h"
#include "tests/plugins/mini_graph.h"

namespace mf {
namespace {

std::string plugin_path(const std::string& file_stem) {
  return std::filesystem::canonical(std::string(MF_TEST_PLUGIN_DIR) + "/" +
                                    plugin_file_name(file_stem))
      .string();
}

bool contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}

bool has(const std::vector<std::string>& v, const std::string& x) {
  return std::find(v.begin(), v.end(), x) != v.end();
}

class PluginLoaderTest : public ::testing::Test {
 protected:
  PluginLoaderTest() : loader_(registry_) { loader_.set_search_path({MF_TEST_PLUGIN_DIR}); }
  std::string refusal(const std::string& stem) {
    auto r = loader_.load_file(plugin_path(stem));
    EXPECT_FALSE(r.ok()) << stem << " loaded but should be refused";
    return r.ok() ? std::string() : r.status().message();
  }
  Registry registry_;
  PluginLoader loader_;
};

TEST_F(PluginLoaderTest, LoadsPluginWhoseOperatorsAndResourcesAppearPrefixed) {
  auto r = loader_.load("test_alpha");
  ASSERT_TRUE(r.ok()) << r.status().message();
  const LoadedPlugin* p = r.value();
  EXPECT_EQ(p->name, "test_alpha");
  EXPECT_EQ(p->version, "1.0.0");
  EXPECT_EQ(p->build_id, host_plugin_build_id());
  EXPECT_EQ(p->path, plugin_path("test_alpha"));
  EXPECT_EQ(registry_.operator_names(),
            (std::vector<std::string>{"test_alpha.apply_gain", "test_alpha.scale",
                                      "test_alpha.shift", "test_alpha.source"}));
  EXPECT_EQ(registry_.resource_names(), std::vector<std::string>{"test_alpha.gain"});
  ASSERT_NE(registry_.find_operator("test_alpha.scale"), nullptr);
  EXPECT_EQ(registry_.find_operator("test_alpha.scale")->owner, p);
  EXPECT_EQ(registry_.find_resource("test_alpha.gain")->owner, p);
  EXPECT_EQ(loader_.find_loaded("test_alpha"), p);
  // Loading again, by name or by file, gives the same plugin.
  EXPECT_EQ(loader_.load("test_alpha").value(), p);
  EXPECT_EQ(loader_.load_file(p->path).value(), p);
  EXPECT_EQ(loader_.loaded().size(), 1u);
}

TEST_F(PluginLoaderTest, HostBuildIdNamesCompilerStdlibAndCoreAbi) {
  std::string id = host_plugin_build_id();
  EXPECT_TRUE(contains(id, "gcc-") || contains(id, "clang-")) << id;
  EXPECT_TRUE(contains(id, "libstdc++-") || contains(id, "libc++-")) << id;
  EXPECT_TRUE(contains(id, "core-abi=" MF_PLUGIN_STR(MF_CORE_ABI_VERSION))) << id;
}

TEST_F(PluginLoaderTest, RefusesAbiMajorMismatchNamingFileAndVersions) {
  std::string m = refusal("test_bad_abi_major");
  EXPECT_TRUE(contains(m, plugin_path("test_bad_abi_major"))) << m;
  EXPECT_TRUE(contains(m, "plugin ABI 99.0")) << m;
  EXPECT_TRUE(contains(m, "host plugin ABI " + std::to_string(host_plugin_abi_major()) + "." +
                              std::to_string(host_plugin_abi_minor())))
      << m;
  EXPECT_TRUE(registry_.operator_names().empty());
  EXPECT_TRUE(loader_.loaded().empty());
}

TEST_F(PluginLoaderTest, RefusesNewerAbiMinor) {
  std::string m = refusal("test_bad_abi_minor");
  std::string newer = "plugin ABI " + std::to_string(host_plugin_abi_major()) + "." +
                      std::to_string(host_plugin_abi_minor() + 1);
  EXPECT_TRUE(contains(m, newer)) << m;
  EXPECT_TRUE(contains(m, "newer than the host")) << m;
  EXPECT_TRUE(contains(m, "plugin 'test_bad_abi_minor' version '0.0.1'")) << m;
  EXPECT_TRUE(contains(m, plugin_path("test_bad_abi_minor"))) << m;
}

TEST_F(PluginLoaderTest, RefusesDescriptorTooSmall) {
  std::string m = refusal("test_small_descriptor");
  EXPECT_TRUE(contains(m, "descriptor of 8 bytes")) << m;
  EXPECT_TRUE(contains(m, plugin_path("test_small_descriptor"))) << m;
}

TEST_F(PluginLoaderTest, RefusesBuildIdMismatchNamingBothBuildIds) {
  std::string m = refusal("test_bad_build_id");
  EXPECT_TRUE(contains(m, plugin_path("test_bad_build_id"))) << m;
  EXPECT_TRUE(contains(m, "version '0.0.1'")) << m;
  EXPECT_TRUE(contains(m, "gcc-1.0.0;libstdc++-19990101-cxx11abi0;core-abi=0")) << m;
  EXPECT_TRUE(contains(m, host_plugin_build_id())) << m;
}

TEST_F(PluginLoaderTest, RefusesLibraryWithoutEntry) {
  std::string m = refusal("test_no_entry");
  EXPECT_TRUE(contains(m, plugin_path("test_no_entry"))) << m;
  EXPECT_TRUE(contains(m, "no entry 'mf_plugin_descriptor'")) << m;
  EXPECT_TRUE(contains(m, "host plugin ABI")) << m;
}

TEST_F(PluginLoaderTest, RefusesFileThatIsNotALibrary) {
  std::string path = std::filesystem::temp_directory_path() / "mf_not_a_library.so";
  std::ofstream(path) << "not an ELF file";
  auto r = loader_.load_file(path);
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(contains(r.status().message(), "cannot load plugin file '" + path + "'"))
      << r.status().message();
  std::filesystem::remove(path);
}

// Issue 13 row 11: a truncated library used to be mapped by dlopen and fault (SIGBUS) when a
// segment past the end of the file was touched; now it is refused before dlopen, naming the file.
TEST_F(PluginLoaderTest, RefusesTruncatedLibraryNamingFile) {
  namespace fs = std::filesystem;
  const std::string whole = plugin_path("test_alpha");
  const auto size = fs::file_size(whole);
  const fs::path dir =
      fs::temp_directory_path() / ("mf_truncated_plugin_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  // Cut inside the header, the program headers, the segments and the section headers.
  int k = 0;
  for (uintmax_t cut : {uintmax_t{40}, uintmax_t{100}, size / 4, size / 2, size - 1}) {
    const std::string path = (dir / ("libmf_plugin_cut" + std::to_string(k++) + ".so")).string();
    fs::copy_file(whole, path, fs::copy_options::overwrite_existing);
    fs::resize_file(path, cut);
    auto r = loader_.load_file(path);
    ASSERT_FALSE(r.ok()) << "a copy cut to " << cut << " of " << size << " bytes loaded";
    const std::string m = r.status().message();
    EXPECT_TRUE(contains(m, "cannot load plugin file '" + path + "'")) << m;
    if (cut > 64) {
      EXPECT_TRUE(contains(m, "truncated")) << m;
    }
  }
  EXPECT_TRUE(loader_.loaded().empty());
  EXPECT_TRUE(registry_.operator_names().empty());
  fs::remove_all(dir);
}

TEST_F(PluginLoaderTest, RefusesNameCollisionNamingBothFilesAndVersions) {
  ASSERT_TRUE(loader_.load("test_alpha").ok());
  auto r = loader_.load_file(plugin_path("test_alpha_v2"));
  ASSERT_FALSE(r.ok());
  const std::string m = r.status().message();
  EXPECT_TRUE(contains(m, plugin_path("test_alpha_v2"))) << m;
  EXPECT_TRUE(contains(m, plugin_path("test_alpha"))) << m;
  EXPECT_TRUE(contains(m, "version '2.0.0'")) << m;
  EXPECT_TRUE(contains(m, "version '1.0.0'")) << m;
  EXPECT_TRUE(contains(m, "collides")) << m;
  EXPECT_EQ(registry_.find_operator("test_alpha.scale")->owner, loader_.find_loaded("test_alpha"));
  EXPECT_EQ(loader_.find_loaded("test_alpha")->version, "1.0.0");
}

TEST_F(PluginLoaderTest, RefusesUnprefixedRegistrationAndPublishesNothing) {
  std::string m = refusal("test_unprefixed");
  EXPECT_TRUE(contains(m, "'other.scale'")) << m;
  EXPECT_TRUE(contains(m, "not prefixed with 'test_unprefixed.'")) << m;
  EXPECT_TRUE(contains(m, plugin_path("test_unprefixed"))) << m;
  EXPECT_TRUE(contains(m, "version '0.1.0'")) << m;
  EXPECT_EQ(registry_.find_operator("test_unprefixed.ok"), nullptr);
  EXPECT_TRUE(registry_.operator_names().empty());
}

TEST_F(PluginLoaderTest, RefusesNameThatOnlySharesTheLetters) {
  std::string m = refusal("test_unprefixed_edge");
  EXPECT_TRUE(contains(m, "'test_unprefixedx.scale'")) << m;
  EXPECT_TRUE(registry_.operator_names().empty());
}

TEST_F(PluginLoaderTest, ReportsExceptionFromRegisterFunctionAsError) {
  std::string m = refusal("test_throws");
  EXPECT_TRUE(contains(m, "boom from test_throws")) << m;
  EXPECT_TRUE(contains(m, plugin_path("test_throws"))) << m;
}

TEST_F(PluginLoaderTest, RefusesEntryAlreadyInRegistryAndPublishesNothing) {
  OperatorContract c;
  c.name = "test_beta.shift";
  c.outputs = {{"y", "scalar.f64", {}, "", false}};
  ASSERT_TRUE(registry_
                  .add_operator(
                      c, [] { return Result<std::unique_ptr<Operator>>(Status::error("unused")); })
                  .ok());
  auto r = loader_.load("test_beta");
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(contains(r.status().message(), "test_beta.shift")) << r.status().message();
  EXPECT_TRUE(contains(r.status().message(), plugin_path("test_beta"))) << r.status().message();
  EXPECT_EQ(registry_.operator_names(), std::vector<std::string>{"test_beta.shift"});
  EXPECT_EQ(loader_.find_loaded("test_beta"), nullptr);
}

TEST_F(PluginLoaderTest, NotFoundListsEverySearchedDirectory) {
  loader_.set_search_path({"/nonexistent/a", "/nonexistent/b"});
  auto r = loader_.find("mappo");
  ASSERT_FALSE(r.ok());
  const std::string m = r.status().message();
  EXPECT_TRUE(contains(m, "libmf_plugin_mappo.so")) << m;
  EXPECT_TRUE(contains(m, "/nonexistent/a, /nonexistent/b")) << m;
  EXPECT_FALSE(loader_.find("Not-A-Name").ok());
}

TEST_F(PluginLoaderTest, SearchPathIsEnvThenBuildTreeThenInstallDir) {
  ASSERT_EQ(setenv("MARLFLOW_PLUGIN_PATH", "/x/one::/x/two", 1), 0);
  std::vector<std::string> dirs = PluginLoader::default_search_path();
  unsetenv("MARLFLOW_PLUGIN_PATH");
  ASSERT_EQ(dirs.size(), 4u);
  EXPECT_EQ(dirs[0], "/x/one");
  EXPECT_EQ(dirs[1], "/x/two");
  EXPECT_EQ(dirs[2], std::string(MF_BINARY_DIR) + "/plugins");
  EXPECT_TRUE(contains(dirs[3], "/marlflow/plugins")) << dirs[3];
}

TEST_F(PluginLoaderTest, FindsPluginThroughEnvironmentPath) {
  ASSERT_EQ(setenv("MARLFLOW_PLUGIN_PATH", MF_TEST_PLUGIN_DIR, 1), 0);
  PluginLoader fresh(registry_);
  unsetenv("MARLFLOW_PLUGIN_PATH");
  auto r = fresh.find("test_beta");
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_EQ(std::filesystem::canonical(r.value()).string(), plugin_path("test_beta"));
}

bool mapped(const std::string& path) {
  std::ifstream maps("/proc/self/maps");
  std::string line;
  while (std::getline(maps, line))
    if (contains(line, path)) return true;
  return false;
}

TEST_F(PluginLoaderTest, RetiredPluginVanishesFromLookupButLiveGraphKeepsRunning) {
  auto r = loader_.load("test_alpha");
  ASSERT_TRUE(r.ok()) << r.status().message();
  const LoadedPlugin* p = r.value();
  test::MiniGraph g(3);
  ASSERT_TRUE(g.add_node(registry_, "scale", "test_alpha.scale").ok());
  EXPECT_EQ(loader_.live_uses("test_alpha"), 1);

  ASSERT_TRUE(loader_.retire("test_alpha").ok());
  EXPECT_EQ(registry_.find_operator("test_alpha.scale"), nullptr);
  EXPECT_FALSE(has(registry_.operator_names(), "test_alpha.shift"));
  EXPECT_EQ(registry_.find_resource("test_alpha.gain"), nullptr);
  EXPECT_EQ(loader_.find_loaded("test_alpha"), nullptr);
  EXPECT_TRUE(p->retired);
  EXPECT_EQ(loader_.live_uses("test_alpha"), 1);

  auto y = g.run();  // the built graph still runs the retired operator
  ASSERT_TRUE(y.ok()) << y.status().message();
  EXPECT_EQ(y.value(), (std::vector<float>{2, 4, 6}));

  // The library stays mapped, also once the last user is gone.
  g.clear();
  EXPECT_EQ(loader_.live_uses("test_alpha"), 0);
  EXPECT_TRUE(mapped(p->path));
  Dl_info info{};
  void* entry = dlsym(p->handle, MF_PLUGIN_ENTRY_NAME);
  ASSERT_NE(entry, nullptr);
  ASSERT_NE(dladdr(entry, &info), 0);
  EXPECT_EQ(std::filesystem::canonical(info.dli_fname).string(), p->path);

  // A retired plugin can be loaded again.
  auto again = loader_.load("test_alpha");
  ASSERT_TRUE(again.ok()) << again.status().message();
  EXPECT_NE(again.value(), p);
  EXPECT_NE(registry_.find_operator("test_alpha.scale"), nullptr);
  EXPECT_FALSE(loader_.retire("test_gamma").ok());
}

TEST_F(PluginLoaderTest, PipelineHookLoadsIntoItsOwnRegistryOnly) {
  auto hook = loader_.pipeline_hook();
  EXPECT_TRUE(hook("test_beta", registry_).ok());
  EXPECT_NE(registry_.find_operator("test_beta.scale"), nullptr);
  Registry other;
  Status s = hook("test_alpha", other);
  EXPECT_FALSE(s.ok());
  EXPECT_TRUE(other.operator_names().empty());
  Status missing = hook("test_missing", registry_);
  EXPECT_FALSE(missing.ok());
  EXPECT_TRUE(contains(missing.message(), "libmf_plugin_test_missing.so")) << missing.message();
}

}  // namespace
}  // namespace mf
