// marlflow: validate, inspect and run dataflow pipelines.
#include <CLI/CLI.hpp>
#include <iostream>

#include "tools/marlflow/commands.h"

namespace mf::cli {
void add_all_commands(CLI::App& app);  // generated from cmd_*.cc
}

int main(int argc, char** argv) {
  CLI::App app{"marlflow: dataflow pipelines for cooperative multi-agent RL"};
  app.require_subcommand(1);
  mf::cli::add_all_commands(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const mf::cli::Exit& e) {
    return e.code;
  }
  return 0;
}
