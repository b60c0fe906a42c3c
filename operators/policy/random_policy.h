// Uniform random discrete policy over the 5 simple_spread actions, from counter-based streams:
// action(e, i) = StreamKey::make(seed, stream_id("policy.random"), episode, step).below(5, e, i, 0)
// so the actions never depend on thread count or row split.
#pragma once

#include <cstdint>

namespace mf::policy {

class RandomPolicy {
 public:
  RandomPolicy(uint64_t seed, int agents) : seed_(seed), agents_(agents) {}

  // Writes actions[e*N + i] for env rows [begin, end). `env` indices are global rows.
  void act_rows(uint64_t episode, uint64_t step, int begin, int end, int32_t* actions) const;

  uint64_t seed() const { return seed_; }
  int agents() const { return agents_; }

 private:
  uint64_t seed_;
  int agents_;
};

}  // namespace mf::policy
