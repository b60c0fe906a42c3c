// Minibatch sampling for PPO epochs: a permutation of S sample indices drawn from the counter-based
// stream (seed, "rl.minibatch", update, epoch) by Fisher-Yates, split into M contiguous
// minibatches whose sizes differ by at most one (the first S % M get one extra index). The
// permutation depends only on the key and S, never on earlier calls. No allocation after
// construction.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "operators/rl/rl_types.h"

namespace mf::rl {

class MinibatchSampler {
 public:
  // samples: T*E*N (per-agent rows) or T*E (shared-state critic rows); 1 <= minibatches <= samples.
  MinibatchSampler(int64_t samples, int minibatches);

  int64_t samples() const { return static_cast<int64_t>(perm_.size()); }
  int minibatch_count() const { return minibatches_; }
  int64_t max_minibatch_size() const;

  // Draws the permutation for (seed, update, epoch).
  void shuffle(uint64_t seed, uint64_t update, uint64_t epoch);
  std::span<const int32_t> permutation() const { return perm_; }
  // Indices of minibatch m in [0, minibatch_count()).
  std::span<const int32_t> minibatch(int m) const;

 private:
  int minibatches_;
  std::vector<int32_t> perm_;
};

// dst row k = src row idx[k], rows of `width` floats (row-major); dst holds idx.size() rows.
void gather_rows(const float* src, int width, std::span<const int32_t> idx, float* dst);
void gather_rows(const int32_t* src, int width, std::span<const int32_t> idx, int32_t* dst);

}  // namespace mf::rl
