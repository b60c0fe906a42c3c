// marlflow: validate, inspect and run dataflow pipelines.
#include <CLI/CLI.hpp>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <vector>

#include "operators/nn/simd.h"
#include "tools/dist/dist.h"
#include "tools/marlflow/commands.h"

namespace mf::cli {
void add_all_commands(CLI::App& app);  // generated from cmd_*.cc
}

namespace {

// The commands that spread their work over the ranks of an MPI job: compare and sweep (their
// runs), train (its envs, data-parallel), bench exchange. Every other command is one process's
// work: R ranks would each do all of it, into the same files.
bool runs_on_ranks(int argc, char** argv) {
  std::vector<const char*> words;  // the command and its subcommand
  for (int i = 1; i < argc && words.size() < 2; ++i)
    if (argv[i][0] != '-') words.push_back(argv[i]);
  auto is = [&](size_t k, const char* name) {
    return words.size() > k && std::strcmp(words[k], name) == 0;
  };
  // bench exchange measures the exchange between ranks.
  return is(0, "compare") || is(0, "sweep") || is(0, "train") ||
         (is(0, "bench") && is(1, "exchange"));
}

int run(int argc, char** argv) {
  CLI::App app{"marlflow: dataflow pipelines for cooperative multi-agent RL"};
  app.require_subcommand(1);
  app.set_version_flag("--version", [] { return mf::cli::version_text(); });
  // Before any subcommand runs: the kernels' target is process-wide. MF_SIMD (which child
  // processes inherit) applies first, and --simd as soon as it is parsed, so that a --version
  // after either names the restricted target.
  if (const char* env = std::getenv("MF_SIMD"); env != nullptr && *env != '\0') {
    if (mf::Status s = mf::nn::simd::use(env); !s.ok()) {
      std::cerr << "error: MF_SIMD: " << s.message() << "\n";
      return 1;
    }
  }
  app.add_option_function<std::string>(
         "--simd",
         [](const std::string& name) {
           if (mf::Status s = mf::nn::simd::use(name); !s.ok())
             throw CLI::ValidationError("--simd", s.message());
         },
         "run the SIMD kernels on this target instead of the best one (benchmarks; the numbers "
         "are the same on every target); the environment variable MF_SIMD does the same")
      ->trigger_on_parse();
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
                << " MPI ranks: only `marlflow compare` and `marlflow sweep` (their runs) and "
                   "`marlflow train` (its envs) spread over the ranks of an mpirun job "
                   "(docs/cli.md)\n";
    mf::dist::release_peers();  // every rank refuses alike: none waits on another
    mf::dist::finish(1);
    return 1;
  }
  const int code = run(argc, argv);
  mf::dist::finish(code);
  return code;
}
