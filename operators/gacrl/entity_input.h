// A network's input row read through the entity encoder (no VAE head, mean pooling): the
// encoder's mu of the row's entities, then `extra` columns passed through from the row (an agent
// id). It is the input of the network above it: the PPO actor's MLP (operators/ppo) and the QMIX
// agent's (operators/qmix), when their `encoder` is "entity". Acting (infer) and training
// (forward) compute the same bits.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "operators/gacrl/entity_encoder.h"

namespace mf::gacrl {

// What an entity input reads: the observation's entity segments and the encoder's shape.
struct EntityTrunk {
  EntityLayout layout;    // layout.obs_width: the observation's width
  EncoderConfig encoder;  // vae false, pool_heads 0
  // "" when the layout fits and the encoder is a plain mean-pooling one; errors say "entity ...".
  std::string check() const;
};

class EntityInput {
 public:
  EntityInput() = default;
  // Input rows are row_width wide (the observation, then e.g. an agent id); columns
  // [extra_offset, extra_offset + extra) follow mu in the output.
  EntityInput(nn::ParamStore<float>& store, const std::string& name, const EntityTrunk& trunk,
              int row_width, int extra_offset, int extra, rng::StreamKey key);
  static void count(nn::ParamCount<float>& n, const EntityTrunk& trunk);  // the tensors it adds
  int out_dim() const { return trunk_.encoder.latent + extra_; }

  // Grow-only sizing of the entity segment index for up to `rows` rows: call before forward, on
  // one thread (forward reads it concurrently). No allocation once it has seen `rows`.
  void reserve(int64_t rows);
  // The scratch forward builds `rows` rows' entities in.
  size_t scratch_floats(int64_t rows) const;
  // rows x out_dim() on tape t; input and scratch must outlive the backward pass.
  nn::Var forward(nn::Tape<float>& t, const float* input, int rows, float* scratch) const;
  // The same without a tape: rows x out_dim() in ws slot `slot` (uses [slot, slot + 6)).
  const float* infer(const float* input, int rows, nn::Workspace<float>& ws, size_t slot) const;

 private:
  EntityTrunk trunk_;  // trunk_.layout.obs_width = the input's row width
  int entities_ = 0;   // M
  int extra_offset_ = 0, extra_ = 0;
  EntityEncoder<float> encoder_;
  std::vector<int32_t> entity_row_;  // entity_row_[r * M + m] = r
};

}  // namespace mf::gacrl
