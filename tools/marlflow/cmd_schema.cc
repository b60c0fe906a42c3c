// marlflow schema: the JSON Schema of the pipeline format.
#include <iostream>

#include "tools/marlflow/commands.h"

namespace mf::cli {

void add_schema_command(CLI::App& app) {
  CLI::App* cmd = app.add_subcommand("schema", "print the JSON Schema of the pipeline format");
  cmd->callback([] { std::cout << pipeline_json_schema().dump(2) << "\n"; });
}

}  // namespace mf::cli
