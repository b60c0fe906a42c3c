// The plugin step of a pipeline load: each name of "plugins" loaded into the registry through
// LoadOptions::load_plugin. It is the one step that changes the registry, and it runs right after
// the plugin list is read so that the operator and resource types the plugins register are
// there when the nodes and resources are looked up.
#include <exception>

#include "graph/validate/context.h"

namespace mf::validate {

void load_plugins(Context& cx, const std::vector<std::pair<std::string, const json*>>& entries) {
  for (const auto& [ptr, entry] : entries) {
    if (!entry->is_string()) {
      cx.add(ptr, "plugin name must be a string", "string", found_value(*entry));
      continue;
    }
    const std::string name = entry->get<std::string>();
    if (!cx.options.load_plugin) {
      cx.add(ptr, "plugin '" + name + "' cannot be loaded: no plugin loader is available");
      continue;
    }
    Status s;
    try {
      s = cx.options.load_plugin(name, cx.registry);
    } catch (const std::exception& ex) {
      s = Status::error(ex.what());
    }
    if (!s.ok()) cx.add(ptr, "plugin '" + name + "' failed to load: " + s.message());
  }
}

}  // namespace mf::validate
