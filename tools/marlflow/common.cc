#include <fstream>
#include <iostream>
#include <string>

#include "tools/marlflow/builtins.h"
#include "tools/marlflow/commands.h"
#include "tools/train/evaluation_pipeline.h"
#include "tools/train/open_check.h"

namespace mf::cli {

Registry& registry() {
  static Registry& reg = []() -> Registry& {
    Registry& r = Registry::global();
    Status s = register_builtins(r);
    if (!s.ok()) std::cerr << "marlflow: registering built-ins failed: " << s.message() << "\n";
    return r;
  }();
  return reg;
}

std::function<Status(const std::string&, Registry&)>& plugin_loader() {
  static std::function<Status(const std::string&, Registry&)> f;
  return f;
}

void add_pipeline_args(CLI::App* cmd, const std::shared_ptr<PipelineArgs>& args) {
  cmd->add_option("file", args->file, "pipeline JSON file")->required();
  cmd->add_option("--seed", args->seed, "override the pipeline seed");
  cmd->add_option("--threads", args->threads, "override the executor threads");
  cmd->add_option("--set", args->sets,
                  "override a value: dotted.path=value (JSON, else string); repeatable");
  cmd->add_option("--max-memory", args->max_memory,
                  "refuse a pipeline whose tensors are estimated to need more (bytes, or with a "
                  "unit: 512MB, 8GB; default: the machine's available memory)")
      ->transform(CLI::AsSizeValue(false));
}

namespace {

// MemAvailable of /proc/meminfo: what the kernel says can be had without swapping. Unknown
// (not Linux, unreadable): no limit.
std::optional<int64_t> available_memory() {
  std::ifstream f("/proc/meminfo");
  const std::string key = "MemAvailable:";
  for (std::string line; std::getline(f, line);)
    if (line.rfind(key, 0) == 0) return std::stoll(line.substr(key.size())) * 1024;  // in kB
  return std::nullopt;
}

}  // namespace

LoadOptions load_options() {
  LoadOptions opt;
  opt.max_memory = available_memory();
  opt.load_plugin = plugin_loader();
  // The evaluation section, then an open of the whole pipeline (after the memory check): a
  // problem only an open finds is reported before any run directory is made.
  opt.passes = {train::check_evaluation, train::check_opens};
  return opt;
}

LoadResult load_pipeline(const PipelineArgs& args) {
  LoadOptions opt = load_options();
  opt.seed = args.seed;
  opt.threads = args.threads;
  if (args.max_memory) opt.max_memory = args.max_memory;
  LoadResult bad;
  for (const auto& s : args.sets) {
    Override o;
    if (!parse_override(s, &o)) {
      Diagnostic d;
      d.file = "<--set>";
      d.message = "override '" + s + "' must be path=value";
      bad.diagnostics.push_back(d);
      continue;
    }
    opt.sets.push_back(o);
  }
  if (!bad.diagnostics.empty()) {
    std::cerr << format_diagnostics(bad.diagnostics);
    return bad;
  }
  LoadResult r = load_pipeline_file(args.file, registry(), opt);
  if (!r.ok()) {
    std::cerr << format_diagnostics(r.diagnostics);
    std::cerr << r.diagnostics.size() << " problem" << (r.diagnostics.size() == 1 ? "" : "s")
              << " in " << args.file << "\n";
  }
  return r;
}

CLI::App* bench_command(CLI::App& app) {
  auto found = app.get_subcommands([](CLI::App* s) { return s->get_name() == "bench"; });
  CLI::App* b = found.empty() ? nullptr : found.front();
  if (b == nullptr) {
    b = app.add_subcommand("bench", "benchmarks (executor, and those other parts add)");
    b->require_subcommand(1);
  }
  return b;
}

}  // namespace mf::cli
