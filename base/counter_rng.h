// Counter-based random streams: every number is a pure function of
// (seed, stream, episode, step, env, agent, draw), so results never depend on thread count,
// block split or evaluation order. There is no generator state to share or to save.
#pragma once

#include <cstdint>
#include <string_view>

namespace mf::rng {

// 64-bit finaliser (MurmurHash3 fmix64 constants); a bijection with full avalanche.
constexpr uint64_t mix64(uint64_t x) {
  x ^= x >> 33;
  x *= 0xff51afd7ed558ccdULL;
  x ^= x >> 33;
  x *= 0xc4ceb9fe1a85ec53ULL;
  x ^= x >> 33;
  return x;
}

// Stable id of a named stream (FNV-1a), so "env.reset" or "policy.random" pick disjoint streams.
constexpr uint64_t stream_id(std::string_view name) {
  uint64_t h = 0xcbf29ce484222325ULL;
  for (char c : name) {
    h ^= static_cast<unsigned char>(c);
    h *= 0x100000001b3ULL;
  }
  return mix64(h);
}

// The per-tick part of a key, hashed once per (seed, stream, episode, step).
struct StreamKey {
  uint64_t base = 0;

  static constexpr StreamKey make(uint64_t seed, uint64_t stream, uint64_t episode, uint64_t step) {
    uint64_t h = mix64(seed + 0x9e3779b97f4a7c15ULL);
    h = mix64(h ^ stream);
    h = mix64(h ^ (episode * 0xd1b54a32d192ed03ULL));
    h = mix64(h ^ (step * 0x8cb92ba72f3d8dd7ULL));
    return StreamKey{h};
  }

  // Raw 64 bits for (env, agent, draw). Two mixing rounds decorrelate neighbouring counters.
  constexpr uint64_t bits(uint64_t env, uint64_t agent, uint64_t draw) const {
    uint64_t c = base ^ (env * 0x9e3779b97f4a7c15ULL);
    c = mix64(c);
    c ^= (agent << 32) ^ draw;
    return mix64(c + 0x632be59bd9b4e019ULL);
  }

  // Uniform in [0, 1) with 53 random bits (same construction as NumPy's random()).
  constexpr double uniform(uint64_t env, uint64_t agent, uint64_t draw) const {
    return static_cast<double>(bits(env, agent, draw) >> 11) * 0x1.0p-53;
  }

  // Uniform in [0, 1) with 24 random bits.
  constexpr float uniform_f(uint64_t env, uint64_t agent, uint64_t draw) const {
    return static_cast<float>(bits(env, agent, draw) >> 40) * 0x1.0p-24f;
  }

  // Uniform integer in [0, n) by the multiply-shift method (bias below 2^-32 for small n).
  constexpr uint32_t below(uint32_t n, uint64_t env, uint64_t agent, uint64_t draw) const {
    return static_cast<uint32_t>(((bits(env, agent, draw) >> 32) * n) >> 32);
  }
};

}  // namespace mf::rng
