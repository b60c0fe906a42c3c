// marlflow bench nn: MLP 18-64-64-5 (ReLU, float32, one thread) forward+backward+Adam at 192 and
// 1,200 rows and the forward-only path at 96 rows; medians of several repeats, in microseconds.
#include <iostream>

#include "bench/nn_workload.h"
#include "operators/nn/simd.h"
#include "tools/marlflow/commands.h"

namespace mf::cli {

void add_bench_nn_command(CLI::App& app) {
  auto repeats = std::make_shared<int>(5);
  auto json = std::make_shared<bool>(false);
  CLI::App* cmd = bench_command(app)->add_subcommand(
      "nn", "MLP 18-64-64-5 train step (fwd+bwd+Adam) at 192/1200 rows, forward at 96 rows");
  cmd->add_option("--repeats", *repeats, "timed repeats (the median is reported)")
      ->check(CLI::Range(1, 100));
  cmd->add_flag("--json", *json, "end with a JSON summary line");
  cmd->callback([repeats, json] {
    const bench::NnBenchResult r = bench::run_nn_bench(*repeats);
    std::cout << "nn MLP 18-64-64-5 float32, 1 thread: step " << r.mlp_step_us_b192
              << " us at 192 rows, " << r.mlp_step_us_b1200 << " us at 1200 rows; forward "
              << r.mlp_forward_us_b96 << " us at 96 rows (medians of " << *repeats << ")\n"
              << "FMA peak " << r.fma_peak_gmac_s << " GMAC/s on " << nn::simd::target()
              << ": the step's multiply-adds alone take " << r.mlp_step_floor_us_b192
              << " us at 192 rows, " << r.mlp_step_floor_us_b1200 << " us at 1200 rows\n";
    if (*json) std::cout << bench::nn_bench_json(r) << "\n";
  });
}

}  // namespace mf::cli
