#include "bench/nn_workload.h"

#include <algorithm>
#include <cstdio>
#include <ctime>

#include "operators/nn/gemm_kernels.h"
#include "operators/nn/simd.h"

namespace mf::bench {

MlpBenchProblem::MlpBenchProblem(int batch, uint64_t seed) : x_(batch, 18), labels_(batch) {
  auto key = rng::StreamKey::make(seed, rng::stream_id("nn.bench"), 0, 0);
  nn::MlpConfig cfg;
  cfg.in = 18;
  cfg.hidden = {64, 64};
  cfg.out = 5;
  cfg.act = nn::Act::kRelu;
  mlp_ = std::make_unique<nn::Mlp<float>>(store_, "mlp", cfg, key);
  nn::AdamConfig ac;
  ac.lr = 3e-4;
  adam_ = std::make_unique<nn::Adam<float>>(store_, ac);
  for (int i = 0; i < batch; ++i) {
    for (int j = 0; j < 18; ++j) x_(i, j) = 2.0f * key.uniform_f(i, j, 1) - 1.0f;
    labels_[i] = static_cast<int32_t>(key.below(5, i, 0, 2));
  }
}

void MlpBenchProblem::step() {
  tape_.reset();
  nn::Var x = tape_.view(x_.data(), static_cast<int>(x_.rows()), 18);
  nn::Var loss = tape_.cross_entropy(mlp_->forward(tape_, x), labels_);
  tape_.backward(loss);
  loss_ = tape_.scalar(loss);
  adam_->step();
}

const float* MlpBenchProblem::forward_only() {
  return mlp_->infer(x_, ws_).data();
}

namespace {
// Thread CPU time: equal to wall time on an idle machine, and not inflated by preemption when
// other processes share the cores (the bench is single-threaded).
double thread_cpu_us() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e6 + static_cast<double>(ts.tv_nsec) * 1e-3;
}

template <class F>
double median_us(F&& f, int iters, int repeats) {
  for (int i = 0; i < std::max(1, iters / 10); ++i) f();
  std::vector<double> t;
  for (int r = 0; r < repeats; ++r) {
    const double t0 = thread_cpu_us();
    for (int i = 0; i < iters; ++i) f();
    t.push_back((thread_cpu_us() - t0) / iters);
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}
}  // namespace

int64_t mlp_step_macs(int rows) {
  const int64_t in = 18, h1 = 64, h2 = 64, out = 5;
  const int64_t forward = in * h1 + h1 * h2 + h2 * out;
  const int64_t input_grads = h1 * h2 + h2 * out;  // none for the first layer's input
  return rows * (2 * forward + input_grads);
}

namespace {
// Peak multiply-adds per second / 1e9 of the current target: the best of `repeats` timed runs
// of the probe (~1.5e9 multiply-adds each with a hardware FMA, 1e8 without).
double fma_peak_gmac_s(int repeats) {
  const int64_t per_iter = nn::kernels::fma_probe_macs_per_iter();
  const double macs = per_iter > 12 ? 1.5e9 : 1e8;
  const int64_t iters = static_cast<int64_t>(macs / static_cast<double>(per_iter));
  volatile float sink = 0;
  double best_us = 0;
  for (int r = 0; r <= repeats; ++r) {  // the first run warms up
    const double t0 = thread_cpu_us();
    sink = sink + nn::kernels::fma_probe(iters, 0.999f, 1e-3f);
    const double us = thread_cpu_us() - t0;
    if (r > 0 && (best_us == 0 || us < best_us)) best_us = us;
  }
  return static_cast<double>(iters * per_iter) / best_us * 1e-3;
}
}  // namespace

NnBenchResult run_nn_bench(int repeats) {
  NnBenchResult r;
  MlpBenchProblem b192(192), b1200(1200), b96(96);
  volatile float sink = 0;
  r.mlp_step_us_b192 = median_us([&] { b192.step(); }, 1000, repeats);
  r.mlp_step_us_b1200 = median_us([&] { b1200.step(); }, 200, repeats);
  r.mlp_forward_us_b96 = median_us([&] { sink = sink + b96.forward_only()[0]; }, 5000, repeats);
  r.fma_peak_gmac_s = fma_peak_gmac_s(repeats);
  r.mlp_step_floor_us_b192 = static_cast<double>(mlp_step_macs(192)) / r.fma_peak_gmac_s * 1e-3;
  r.mlp_step_floor_us_b1200 = static_cast<double>(mlp_step_macs(1200)) / r.fma_peak_gmac_s * 1e-3;
  return r;
}

std::string nn_bench_json(const NnBenchResult& r) {
  char b[512];
  std::snprintf(b, sizeof b,
                "{\"bench\": \"nn\", \"simd_target\": \"%s\", \"mlp_step_us_b192\": %.3f, "
                "\"mlp_step_us_b1200\": %.3f, \"mlp_forward_us_b96\": %.3f, "
                "\"fma_peak_gmac_s\": %.3f, \"mlp_step_floor_us_b192\": %.3f, "
                "\"mlp_step_floor_us_b1200\": %.3f}",
                nn::simd::target().c_str(), r.mlp_step_us_b192, r.mlp_step_us_b1200,
                r.mlp_forward_us_b96, r.fma_peak_gmac_s, r.mlp_step_floor_us_b192,
                r.mlp_step_floor_us_b1200);
  return b;
}

}  // namespace mf::bench
