// Shared fixtures of the PPO operator tests: simple_spread's N = 3 task shape, seeded inputs and
// an entity trunk for the actor's entity encoder.
#pragma once

#include <cstdint>
#include <vector>

#include "base/counter_rng.h"
#include "operators/ppo/config.h"

namespace mf::ppo::test {

inline TaskShape shape3() {
  TaskShape s;
  s.agents = 3;
  s.obs_dim = 18;
  s.state_dim = 54;
  s.actions = 5;
  return s;
}

// rows x dim values in [-1, 1), from the counter stream of `salt`.
inline std::vector<float> make_inputs(int rows, int dim, uint64_t salt) {
  std::vector<float> x(static_cast<size_t>(rows) * dim);
  rng::StreamKey k = rng::StreamKey::make(salt, rng::stream_id("test.inputs"), 0, 0);
  for (int r = 0; r < rows; ++r)
    for (int d = 0; d < dim; ++d)
      x[static_cast<size_t>(r) * dim + d] = 2.0f * k.uniform_f(r, d, 0) - 1.0f;
  return x;
}

// simple_spread's N = 3 row as entities: velocity, position, 3 landmark offsets, 2 agent
// offsets (the 4 communication floats are not entities); a small mean-pooling encoder.
inline gacrl::EntityTrunk entity_trunk3() {
  gacrl::EntityTrunk t;
  t.layout.obs_width = 18;
  t.layout.types = 4;
  t.layout.segments = {{0, 1, 0}, {2, 1, 1}, {4, 3, 2}, {10, 2, 3}};
  t.encoder.types = 4;
  t.encoder.hidden = 32;
  t.encoder.layers = 2;
  t.encoder.latent = 8;
  t.encoder.vae = false;
  return t;
}

}  // namespace mf::ppo::test
