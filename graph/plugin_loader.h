// PluginLoader: finds plugin libraries on a search path, checks their descriptor (size, ABI,
// build id, name), lets them register into a staging registry, checks that every name carries
// the plugin's prefix, and then publishes the entries into the real registry under the plugin's
// owner handle. Libraries are never unloaded. Retiring a plugin withdraws its entries from
// lookup; graphs that hold them keep working. A rebuilt library can replace a loaded one
// (hot swap, see plugin_swap.h). Every refusal names the file and the versions.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

#include "base/status.h"
#include "graph/plugin_swap.h"
#include "graph/registry.h"

namespace mf {

// One loaded library. Its address is the PluginOwner of everything it registered; it lives for
// the rest of the process (like the library).
struct LoadedPlugin : PluginOwner {
  std::string path;       // the file dlopen()ed
  std::string requested;  // the path the caller gave (differs when the loader made a fresh copy)
  std::string version;
  std::string build_id;
  uint32_t abi_major = 0;
  uint32_t abi_minor = 0;
  std::vector<std::string> operators;  // names it registered, sorted
  std::vector<std::string> resources;
  bool retired = false;  // withdrawn from lookup (by retire() or because a newer copy replaced it)
  void* handle = nullptr;  // dlopen handle; never closed
};

// The host's side of the boundary.
uint32_t host_plugin_abi_major();
uint32_t host_plugin_abi_minor();
const char* host_plugin_build_id();  // MF_PLUGIN_BUILD_ID as the core was compiled

// "libmf_plugin_<name>.so"
std::string plugin_file_name(std::string_view plugin_name);

class PluginLoader {
 public:
  explicit PluginLoader(Registry& registry);
  PluginLoader(const PluginLoader&) = delete;
  PluginLoader& operator=(const PluginLoader&) = delete;

  // The loader of Registry::global().
  static PluginLoader& global();

  Registry& registry() const { return registry_; }

  // MARLFLOW_PLUGIN_PATH (colon-separated, read now), then the build-tree plugin directory
  // (MF_PLUGIN_BUILD_DIR), then the installed one (<dir of the core library>/marlflow/plugins).
  static std::vector<std::string> default_search_path();
  // Replaces the search path (default: default_search_path() when the loader was made).
  void set_search_path(std::vector<std::string> dirs);
  std::vector<std::string> search_path() const;

  // The file for a plugin name: the first directory holding plugin_file_name(name). A name
  // containing '/' is taken as a path. The error lists every place that was tried.
  Result<std::string> find(std::string_view name) const;

  // Loads by name through the search path (or a path, see find()). Loading a name that is
  // already loaded (and not retired) returns the loaded plugin.
  Result<const LoadedPlugin*> load(std::string_view name);
  // Loads one file. Refuses: a file that does not open, a missing entry, a descriptor too small,
  // an ABI mismatch (major differs or minor newer than the host), a build-id mismatch, a
  // malformed name, a name already loaded from another file, a failing register function, an
  // entry not named "<plugin>.<...>", or a name already in the registry. Nothing is published
  // unless everything passes.
  Result<const LoadedPlugin*> load_file(const std::string& path);

  // Withdraws every entry of the plugin from lookup (Registry::retire). The library stays
  // mapped; live graphs keep their entries. A retired plugin's name may be loaded again.
  Status retire(std::string_view name);
  // Uses of the plugin's entries still held (by graphs, nodes, ...), retired ones included.
  long live_uses(std::string_view name) const;

  // The active (not retired) plugin of that name, or nullptr.
  const LoadedPlugin* find_loaded(std::string_view name) const;
  // Every plugin this loader loaded, retired ones and replaced copies included, in load order.
  std::vector<const LoadedPlugin*> loaded() const;

  // Hot swap at a tick boundary: makes plugin `to` (a name or a path) available and moves every
  // node / resource of `target` that uses an entry of plugin `from` onto the matching entry of
  // `to` ("from.x" -> "to.x"), checking contracts and handing state over (see swap_nodes()).
  // When `to` names the same plugin as `from` (a rebuilt library), the new library replaces the
  // old one in the registry; if the path was loaded before it is first copied to a fresh path
  // (the dynamic loader caches by path). Nothing changes if anything fails: the old library
  // stays published and the nodes keep their operators; the error says why.
  Result<SwapReport> hot_swap(std::string_view from, std::string_view to, SwapTarget& target,
                              const TickInfo& tick);

  // The hook for LoadOptions::load_plugin (pipelines' "plugins": [...]).
  std::function<Status(const std::string& name, Registry& registry)> pipeline_hook();

 private:
  struct Staged;
  // Opens, checks and stages a file; nothing is published. `replacing` allows the name of the
  // plugin being replaced.
  Result<std::unique_ptr<Staged>> stage(const std::string& path, const std::string& requested,
                                        const LoadedPlugin* replacing);
  Status publish(Staged& staged);
  const LoadedPlugin* find_loaded_locked(std::string_view name) const;
  bool path_loaded_locked(const std::string& canonical) const;

  Registry& registry_;
  mutable std::mutex mu_;
  std::vector<std::string> search_path_;
  std::vector<LoadedPlugin*> plugins_;  // owned by a process-wide arena, never freed
};

}  // namespace mf
