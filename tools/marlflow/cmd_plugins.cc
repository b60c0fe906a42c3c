// marlflow plugins [NAME...]: installs the plugin loader as the pipelines' "plugins" call point
// (for every command) and lists / loads plugins from the search path.
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "graph/plugin_loader.h"
#include "tools/marlflow/commands.h"

namespace mf::cli {

void add_plugins_command(CLI::App& app) {
  // Registered before parsing, so `validate`, `run`, ... load a pipeline's plugins.
  plugin_loader() = PluginLoader::global().pipeline_hook();
  auto names = std::make_shared<std::vector<std::string>>();
  CLI::App* cmd = app.add_subcommand("plugins", "show the plugin search path; load NAMEs");
  cmd->add_option("name", *names, "plugins to load (name or path)");
  cmd->callback([names] {
    registry();
    PluginLoader& loader = PluginLoader::global();
    for (const std::string& d : loader.search_path()) std::cout << "search: " << d << "\n";
    int failed = 0;
    for (const std::string& n : *names) {
      auto r = loader.load(n);
      if (!r.ok()) {
        std::cerr << r.status().message() << "\n";
        ++failed;
        continue;
      }
      const LoadedPlugin* p = r.value();
      std::cout << p->name << " " << p->version << " (" << p->path << "): " << p->operators.size()
                << " operators, " << p->resources.size() << " resources\n";
    }
    if (failed) throw Exit{1};
  });
}

}  // namespace mf::cli
