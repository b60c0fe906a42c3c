// Parameter initialisers. All randomness comes from a counter stream derived from
// (key, parameter name), so a network's initial weights depend only on the seed and the names.
#pragma once

#include <cstdint>
#include <string_view>

#include "base/counter_rng.h"
#include "operators/nn/tape.h"
#include "operators/nn/tensor.h"

namespace mf::nn {

enum class InitKind : uint8_t { kZeros, kOnes, kOrthogonal, kXavierUniform, kXavierNormal };

struct Init {
  InitKind kind = InitKind::kOrthogonal;
  double gain = 1.0;
};

// PyTorch's calculate_gain: relu sqrt(2), tanh 5/3, others 1.
double gain_for(Act act);

// Key of the stream used to initialise the tensor called name.
rng::StreamKey init_key(rng::StreamKey key, std::string_view name);

// Fills w (rows = fan_in, cols = fan_out, the layout of Linear weights).
// Orthogonal: QR of a Gaussian matrix with signs fixed by diag(R) (as torch.nn.init.orthogonal_):
// columns orthonormal when rows >= cols, rows orthonormal otherwise, times gain.
// Xavier: U(-a, a), a = gain * sqrt(6 / (fan_in + fan_out)); normal with sd gain*sqrt(2/(in+out)).
template <class T>
void init_tensor(MatMap<T> w, const Init& init, rng::StreamKey key);

}  // namespace mf::nn
