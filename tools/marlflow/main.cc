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
    // app.exit prints the message; its code is CLI11's own (105 a failed check, 106 a missing
    // argument, 109 an extra one, ...), but docs/cli.md promises 1 on any problem. --help and
    // --version arrive here too, with 0.
    return app.exit(e) == 0 ? 0 : 1;
  } catch (const mf::cli::Exit& e) {
    return e.code;
  }
  return 0;
}
