// NumPy's SeedSequence + PCG64 as used by PettingZoo's reset(seed) (spec section 8), so that
// SimpleSpread::reset_pettingzoo(env, seed) reproduces the reference's initial states exactly.
// Only used for parity with PettingZoo; marlflow's own randomness is counter-based.
#pragma once

#include <array>
#include <cstdint>

namespace mf::env {

// SeedSequence(seed).generate_state(4, uint64): four 64-bit words.
std::array<uint64_t, 4> seed_sequence_words(uint64_t seed);

class Pcg64 {
 public:
  // Generator(PCG64(SeedSequence(seed))).
  explicit Pcg64(uint64_t seed);

  uint64_t next();  // XSL-RR output after advancing
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }  // [0, 1)
  double uniform_pm1() { return -1.0 + 2.0 * uniform(); }  // Generator.uniform(-1, 1)

  uint64_t state_hi() const { return state_hi_; }
  uint64_t state_lo() const { return state_lo_; }
  uint64_t inc_hi() const { return inc_hi_; }
  uint64_t inc_lo() const { return inc_lo_; }

 private:
  uint64_t state_hi_ = 0, state_lo_ = 0, inc_hi_ = 0, inc_lo_ = 0;
};

}  // namespace mf::env
