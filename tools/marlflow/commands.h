// Shared pieces of the marlflow command line. Each subcommand lives in cmd_<name>.cc and defines
// `void add_<name>_command(CLI::App& app)` in namespace mf::cli (registered automatically).
#pragma once

#include <CLI/CLI.hpp>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "graph/pipeline.h"
#include "graph/registry.h"

namespace mf::cli {

// The process registry with every built-in domain registered (once).
Registry& registry();

// Plugin loading call point used for "plugins" in pipelines; the plugin loader installs itself
// here. Unset: pipelines naming plugins fail validation with a clear message.
std::function<Status(const std::string&, Registry&)>& plugin_loader();

// How every command loads a pipeline: plugins through plugin_loader(), the training tools'
// check of the derived evaluation pipeline (train::check_evaluation) as an extra pass, and the
// machine's available memory as the limit of the memory estimate.
LoadOptions load_options();

// FILE, --seed, --threads, --set, --max-memory: the options of every command that loads a pipeline.
struct PipelineArgs {
  std::string file;
  std::optional<uint64_t> seed;
  std::optional<int> threads;
  std::vector<std::string> sets;
  std::optional<int64_t> max_memory;  // --max-memory (bytes); unset: the machine's available
};
void add_pipeline_args(CLI::App* cmd, const std::shared_ptr<PipelineArgs>& args);
// Loads and validates with load_options(); prints diagnostics to stderr on failure.
LoadResult load_pipeline(const PipelineArgs& args);

// The `marlflow bench` command (created on first use), so cmd_bench_<x>.cc files can add
// `marlflow bench <x>` with: bench_command(app)->add_subcommand("x", "...").
CLI::App* bench_command(CLI::App& app);

// `marlflow --version`: revision, compiler and flags, and the SIMD target the kernels chose.
std::string version_text();

// Thrown from a subcommand callback to exit with a code (caught in main).
struct Exit {
  int code;
};

}  // namespace mf::cli
