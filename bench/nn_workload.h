// The nn workload behind `marlflow bench nn` and bench/nn_bench.cc (compiled into both, linked
// into no library): an MLP 18 -> 64 -> 64 -> 5 (ReLU, float32, one thread) trained with
// cross-entropy and Adam, and its forward-only path.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "operators/nn/modules.h"
#include "operators/nn/optim.h"
#include "operators/nn/tape.h"

namespace mf::bench {

struct NnBenchResult {
  double mlp_step_us_b192 = 0;    // forward + backward + Adam, 192 rows
  double mlp_step_us_b1200 = 0;   // same, 1,200 rows
  double mlp_forward_us_b96 = 0;  // forward-only path, 96 rows
  // What the step's GEMMs alone cost at the CPU's peak: the FMA throughput of the current SIMD
  // target (best of the repeats of nn::kernels::fma_probe, multiply-adds per second / 1e9) and
  // the step's time if its multiply-adds ran at that rate and nothing else took any time.
  double fma_peak_gmac_s = 0;
  double mlp_step_floor_us_b192 = 0;
  double mlp_step_floor_us_b1200 = 0;
};

// The multiply-adds of one MLP 18-64-64-5 training step of `rows` rows: the forward products,
// the weight gradients, and the input gradients of every layer but the first (the data needs
// none).
int64_t mlp_step_macs(int rows);

// One training problem of the benchmark: fixed random inputs and labels for `batch` rows.
class MlpBenchProblem {
 public:
  explicit MlpBenchProblem(int batch, uint64_t seed = 1);
  void step();                  // one forward + backward + Adam update
  const float* forward_only();  // one forward-only pass; returns the logits
  float last_loss() const { return loss_; }

 private:
  nn::ParamStore<float> store_;
  std::unique_ptr<nn::Mlp<float>> mlp_;
  std::unique_ptr<nn::Adam<float>> adam_;
  nn::Tape<float> tape_;
  nn::Workspace<float> ws_;
  nn::Mat<float> x_;
  std::vector<int32_t> labels_;
  float loss_ = 0;
};

// Median over `repeats` timed runs (after a warm-up) of the per-call thread CPU time in
// microseconds (wall time on an idle machine; robust when other work shares the cores).
NnBenchResult run_nn_bench(int repeats = 5);
// {"bench": "nn", "simd_target": ..., "mlp_step_us_b192": ..., "mlp_step_us_b1200": ...,
//  "mlp_forward_us_b96": ..., "fma_peak_gmac_s": ..., "mlp_step_floor_us_b192": ...,
//  "mlp_step_floor_us_b1200": ...}
std::string nn_bench_json(const NnBenchResult& r);

}  // namespace mf::bench
