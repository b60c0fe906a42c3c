// marlflow run FILE [--trace out.json]: runs the schedule and prints per-node timings.
#include <chrono>
#include <iostream>

#include "graph/runtime.h"
#include "operators/metrics/metrics_ops.h"
#include "tools/marlflow/commands.h"

namespace mf::cli {

void add_run_command(CLI::App& app) {
  auto args = std::make_shared<PipelineArgs>();
  auto trace = std::make_shared<std::string>();
  auto serial = std::make_shared<bool>(false);
  auto json_stats = std::make_shared<bool>(false);
  CLI::App* cmd = app.add_subcommand("run", "run a pipeline's schedule");
  add_pipeline_args(cmd, args);
  cmd->add_option("--trace", *trace, "write a Chrome trace (Perfetto) of every node run");
  cmd->add_flag("--serial", *serial, "use the serial reference executor");
  cmd->add_flag("--json", *json_stats, "print the per-node table as JSON");
  cmd->callback([args, trace, serial, json_stats] {
    LoadResult r = load_pipeline(*args);
    if (!r.ok()) throw Exit{1};
    RuntimeOptions opt;
    opt.executor = *serial ? ExecutorKind::kSerial : ExecutorKind::kTbb;
    opt.trace = !trace->empty();
    auto rt = Runtime::create(r.pipeline, opt);
    if (!rt.ok()) {
      std::cerr << "error: " << rt.status().message() << "\n";
      throw Exit{1};
    }
    Runtime& runtime = *rt.value();
    const auto t0 = std::chrono::steady_clock::now();
    Status st = runtime.run_schedule();
    const double secs =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!trace->empty()) {
      Status ts = runtime.write_trace(*trace);
      if (!ts.ok()) std::cerr << "error: " << ts.message() << "\n";
    }
    if (!st.ok()) {
      std::cerr << "error: " << st.message() << "\n";
      throw Exit{1};
    }
    if (*json_stats) {
      std::cout << runtime.stats_json().dump(2) << "\n";
    } else {
      std::cout << "pipeline '" << r.pipeline->name << "': " << runtime.ticks() << " ticks over "
                << r.pipeline->schedule.episodes << " episodes in " << secs << " s ("
                << runtime.threads() << " threads, " << (*serial ? "serial" : "tbb")
                << " executor)\n";
      runtime.print_stats(std::cout);
      std::cout << format_runtime_reports(runtime);  // metric tables of every EpisodeReporter
    }
  });
}

}  // namespace mf::cli
