#include "operators/rl/minibatch.h"

#include <cstddef>
#include <cstring>
#include <numeric>
#include <utility>

#include "base/counter_rng.h"

namespace mf::rl {

MinibatchSampler::MinibatchSampler(int64_t samples, int minibatches)
    : minibatches_(minibatches), perm_(static_cast<size_t>(samples)) {
  std::iota(perm_.begin(), perm_.end(), 0);
}

int64_t MinibatchSampler::max_minibatch_size() const {
  const int64_t s = samples();
  return s / minibatches_ + (s % minibatches_ != 0 ? 1 : 0);
}

void MinibatchSampler::shuffle(uint64_t seed, uint64_t update, uint64_t epoch) {
  static constexpr uint64_t kStream = rng::stream_id("rl.minibatch");
  const rng::StreamKey key = rng::StreamKey::make(seed, kStream, update, epoch);
  std::iota(perm_.begin(), perm_.end(), 0);
  for (size_t i = perm_.size(); i > 1; --i) {
    const uint32_t j = key.below(static_cast<uint32_t>(i), 0, 0, i - 1);
    std::swap(perm_[i - 1], perm_[j]);
  }
}

std::span<const int32_t> MinibatchSampler::minibatch(int m) const {
  const int64_t s = samples();
  const int64_t base = s / minibatches_;
  const int64_t extra = s % minibatches_;
  const int64_t begin = m * base + (m < extra ? m : extra);
  const int64_t size = base + (m < extra ? 1 : 0);
  return std::span<const int32_t>(perm_).subspan(static_cast<size_t>(begin),
                                                 static_cast<size_t>(size));
}

void gather_rows(const float* src, int width, std::span<const int32_t> idx, float* dst) {
  const size_t w = static_cast<size_t>(width);
  for (size_t k = 0; k < idx.size(); ++k) {
    std::memcpy(dst + k * w, src + static_cast<size_t>(idx[k]) * w, w * sizeof(float));
  }
}

void gather_rows(const int32_t* src, int width, std::span<const int32_t> idx, int32_t* dst) {
  const size_t w = static_cast<size_t>(width);
  for (size_t k = 0; k < idx.size(); ++k) {
    std::memcpy(dst + k * w, src + static_cast<size_t>(idx[k]) * w, w * sizeof(int32_t));
  }
}

}  // namespace mf::rl
