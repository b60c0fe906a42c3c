// The step and observe loops of SimpleSpread, dispatched to the best SIMD target at run time
// (step_kernels.cc). SimpleSpread is their only caller: it hands them views of its arrays.
#pragma once

#include <cstdint>

namespace mf::env::kernels {

// SimpleSpread's state and per-step outputs, index e*N + i (per-env arrays: index e).
struct StepArrays {
  int n = 0;
  int max_cycles = 0;
  double local_ratio = 0.0;
  double *px, *py, *vx, *vy;
  const double *lx, *ly;
  double *rewards, *global, *local, *nearest;
  int32_t *colliding, *step_count;
  uint8_t* truncated;
};

struct ObserveArrays {
  int n = 0;
  const double *px, *py, *vx, *vy, *lx, *ly;
};

// One physics step plus rewards for env rows [begin, end) (SimpleSpread::step_rows).
void step_discrete(const StepArrays& w, int begin, int end, const int32_t* actions);
void step_continuous(const StepArrays& w, int begin, int end, const float* actions);
// Observations of rows [begin, end) into the full [E, N, 6N] array `obs`.
void observe(const ObserveArrays& w, int begin, int end, float* obs);
void observe(const ObserveArrays& w, int begin, int end, double* obs);

}  // namespace mf::env::kernels
