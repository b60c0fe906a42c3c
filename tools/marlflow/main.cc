// marlflow: validate, inspect and run dataflow pipelines.
#include <CLI/CLI.hpp>
#include <cstring>
#include <iostream>

#include "operators/nn/simd.h"
#include "tools/dist/dist.h"
#include "tools/marlflow/commands.h"

namespace mf::cli {
void add_all_commands(CLI::App& app);  // generated from cmd_*.cc
}

namespace {

// The commands that spread their work over the ranks of an MPI job. Every other command is one
// process's work: R ranks would each do all of it, into the same files.
bool runs_on_ranks(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    if (argv[i][0] == '-') continue;
    return std::strcmp(argv[i], "compare") == 0 || std::strcmp(argv[i], "sweep") == 0;
  }
  return false;
}

int run(int argc, char** argv) {
  CLI::App app{"marlflow: dataflow pipelines for cooperative multi-agent RL"};
  app.require_subcommand(1);
  app.set_version_flag("--version", [] { return mf::cli::version_text(); });
  // Before any subcommand runs: the kernels' target is process-wide.
  app.add_option_function<std::string>(
         "--simd",
         [](const std::string& name) {
           if (mf::Status s = mf::nn::simd::use(name); !s.ok())
             throw CLI::ValidationError("--simd", s.message());
         },
         "run the SIMD kernels on this target instead of the best one (benchmarks; the numbers "
         "are the same on every target)")
      ->envname("MF_SIMD");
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

}  // namespace

int main(int argc, char** argv) {
  if (mf::Status s = mf::dist::init(&argc, &argv); !s.ok()) {
    std::cerr << "error: " << s.message() << "\n";
    return 1;
  }
  const mf::dist::World& world = mf::dist::world();
  if (world.size > 1 && !runs_on_ranks(argc, argv)) {
    if (world.rank == 0)
      std::cerr << "error: this command runs as one process, not as " << world.size
                << " MPI ranks: only `marlflow compare` and `marlflow sweep` spread their runs "
                   "over the ranks of an mpirun job (docs/cli.md)\n";
    mf::dist::release_peers();  // every rank refuses alike: none waits on another
    mf::dist::finish(1);
    return 1;
  }
  const int code = run(argc, argv);
  mf::dist::finish(code);
  return code;
}
