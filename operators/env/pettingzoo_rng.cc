#include "operators/env/pettingzoo_rng.h"

namespace mf::env {
namespace {

__extension__ typedef unsigned __int128 U128;

constexpr U128 kPcgMultiplier =
    (static_cast<U128>(0x2360ED051FC65DA4ULL) << 64) | static_cast<U128>(0x4385DF649FCCF645ULL);

U128 make128(uint64_t hi, uint64_t lo) {
  return (static_cast<U128>(hi) << 64) | lo;
}

}  // namespace

std::array<uint64_t, 4> seed_sequence_words(uint64_t seed) {
  // Entropy: the seed as little-endian 32-bit words ([0] for seed 0).
  uint32_t entropy[2] = {static_cast<uint32_t>(seed), static_cast<uint32_t>(seed >> 32)};
  const int entropy_len = (seed >> 32) != 0 ? 2 : 1;

  uint32_t h = 0x43b0d7e5u;
  auto hashmix = [&h](uint32_t value) {
    value ^= h;
    h *= 0x931e8875u;
    value *= h;
    value ^= value >> 16;
    return value;
  };
  auto mix = [](uint32_t x, uint32_t y) {
    uint32_t r = 0xca01f9ddu * x - 0x4973f715u * y;
    r ^= r >> 16;
    return r;
  };

  uint32_t pool[4];
  for (int i = 0; i < 4; ++i) pool[i] = hashmix(i < entropy_len ? entropy[i] : 0u);
  for (int src = 0; src < 4; ++src) {
    for (int dst = 0; dst < 4; ++dst) {
      if (dst != src) pool[dst] = mix(pool[dst], hashmix(pool[src]));
    }
  }
  // A 64-bit seed has at most two entropy words: no further mixing rounds.

  uint32_t g = 0x8b51f9ddu;
  uint32_t out[8];
  for (int n = 0; n < 8; ++n) {
    uint32_t w = pool[n % 4];
    w ^= g;
    g *= 0x58f38dedu;
    w *= g;
    w ^= w >> 16;
    out[n] = w;
  }
  std::array<uint64_t, 4> words{};
  for (int m = 0; m < 4; ++m) {
    words[m] = static_cast<uint64_t>(out[2 * m]) | (static_cast<uint64_t>(out[2 * m + 1]) << 32);
  }
  return words;
}

Pcg64::Pcg64(uint64_t seed) {
  const std::array<uint64_t, 4> w = seed_sequence_words(seed);
  const U128 initstate = make128(w[0], w[1]);
  const U128 initseq = make128(w[2], w[3]);
  const U128 inc = (initseq << 1) | 1u;
  U128 state = 0;
  state = state * kPcgMultiplier + inc;
  state = state + initstate;
  state = state * kPcgMultiplier + inc;
  state_hi_ = static_cast<uint64_t>(state >> 64);
  state_lo_ = static_cast<uint64_t>(state);
  inc_hi_ = static_cast<uint64_t>(inc >> 64);
  inc_lo_ = static_cast<uint64_t>(inc);
}

uint64_t Pcg64::next() {
  U128 state = make128(state_hi_, state_lo_);
  state = state * kPcgMultiplier + make128(inc_hi_, inc_lo_);
  state_hi_ = static_cast<uint64_t>(state >> 64);
  state_lo_ = static_cast<uint64_t>(state);
  const uint64_t x = state_hi_ ^ state_lo_;
  const unsigned rot = static_cast<unsigned>(state >> 122);
  return (x >> rot) | (x << ((64u - rot) & 63u));
}

}  // namespace mf::env
