#include "operators/policy/random_policy.h"

#include "base/counter_rng.h"

namespace mf::policy {

void RandomPolicy::act_rows(uint64_t episode, uint64_t step, int begin, int end,
                            int32_t* actions) const {
  const rng::StreamKey key =
      rng::StreamKey::make(seed_, rng::stream_id("policy.random"), episode, step);
  const int64_t n = agents_;
  for (int64_t e = begin; e < end; ++e) {
    for (int64_t i = 0; i < n; ++i) {
      actions[e * n + i] =
          static_cast<int32_t>(key.below(5, static_cast<uint64_t>(e), static_cast<uint64_t>(i), 0));
    }
  }
}

}  // namespace mf::policy
