// marlflow bench executor: per-run overhead of the executor on a 10-node graph of trivial ops.
#include <chrono>
#include <iostream>

#include "bench/executor_workload.h"
#include "graph/runtime.h"
#include "tools/marlflow/commands.h"

namespace mf::cli {

void add_bench_executor_command(CLI::App& app) {
  auto threads = std::make_shared<int>(2);
  auto runs = std::make_shared<int64_t>(20000);
  auto serial = std::make_shared<bool>(false);
  auto json = std::make_shared<bool>(false);
  CLI::App* cmd = bench_command(app)->add_subcommand(
      "executor", "runs/s and us of overhead per node run, 10-node graph of trivial operators");
  cmd->add_option("--threads", *threads, "executor threads")->check(CLI::Range(1, 256));
  cmd->add_option("--runs", *runs, "timed graph runs")
      ->check(CLI::Range(int64_t{1}, int64_t{1} << 40));
  cmd->add_flag("--serial", *serial, "serial reference executor instead of TBB");
  cmd->add_flag("--json", *json, "end with a JSON summary line");
  cmd->callback([threads, runs, serial, json] {
    LoadResult r = load_pipeline_json(bench::executor_bench_pipeline(*threads), registry());
    if (!r.ok()) {
      std::cerr << format_diagnostics(r.diagnostics);
      throw Exit{1};
    }
    RuntimeOptions opt;
    opt.executor = *serial ? ExecutorKind::kSerial : ExecutorKind::kTbb;
    auto rt = Runtime::create(r.pipeline, opt);
    if (!rt.ok()) {
      std::cerr << "error: " << rt.status().message() << "\n";
      throw Exit{1};
    }
    Runtime& runtime = *rt.value();
    const int g = r.pipeline->graph_index("bench");
    const int64_t nodes =
        static_cast<int64_t>(r.pipeline->graphs[static_cast<size_t>(g)].nodes.size());
    for (int64_t i = 0; i < 1000; ++i) (void)runtime.run_graph(g, 0, i);  // warm up
    const auto t0 = std::chrono::steady_clock::now();
    for (int64_t i = 0; i < *runs; ++i) {
      Status st = runtime.run_graph(g, 0, i);
      if (!st.ok()) {
        std::cerr << "error: " << st.message() << "\n";
        throw Exit{1};
      }
    }
    const double secs =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double runs_per_s = static_cast<double>(*runs) / secs;
    const double us_per_node = secs * 1e6 / static_cast<double>(*runs * nodes);
    std::cout << "executor " << (*serial ? "serial" : "tbb") << ", threads " << *threads << ", "
              << nodes << " nodes: " << runs_per_s << " runs/s, " << us_per_node
              << " us per node run\n";
    if (*json) {
      nlohmann::ordered_json j = {{"bench", "executor"},
                                  {"threads", *threads},
                                  {"nodes", nodes},
                                  {"executor", *serial ? "serial" : "tbb"},
                                  {"runs", *runs},
                                  {"runs_per_s", runs_per_s},
                                  {"us_per_node_run", us_per_node}};
      std::cout << j.dump() << "\n";
    }
  });
}

}  // namespace mf::cli
