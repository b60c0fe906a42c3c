// GACRL's encoder: an agent's observation read as a set of 2-D entities (own velocity, own
// position, each landmark's offset, each other agent's offset; the communication slots dropped),
// each tagged with a one-hot of its type. A 1-D convolution with kernel 1 over the entity axis
// (one shared per-entity layer stack; entities are laid out as rows, [rows * M, 2 + types]),
// mean pooling over the entities of each agent (optionally beside attention pooling,
// `pool_heads`), then mu and log sigma^2 of the latent. Nothing
// depends on the number of entities M, hence on N: the same weights encode any team size.
// The decoder (training loss only) reconstructs each entity's two values from the latent and the
// entity's type; the VAE loss is reconstruction MSE + beta * KL(q(z) || N(0, 1)).
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "operators/nn/modules.h"

namespace mf::gacrl {

// `count` consecutive 2-D entities of type `type` at `offset` of the observation row.
struct EntitySegment {
  int offset = 0;
  int count = 1;
  int type = 0;
  // Read only the `nearest` entities of the segment closest to the agent (the smallest norms of
  // their offsets, ties to the lower index), kept in segment order; 0 or >= count: all of them.
  // A fixed-size local view: with it the encoder of a larger team sees what it saw at a smaller
  // one (the nearest 3 landmarks and 2 agents, say), whatever N is.
  int nearest = 0;
  int kept() const { return nearest > 0 && nearest < count ? nearest : count; }
  static constexpr int kMaxNearestOf = 256;  // the most entities a `nearest` segment chooses from
};

struct EntityLayout {
  int obs_width = 0;
  int types = 4;
  std::vector<EntitySegment> segments;  // the ones to read (communication slots left out)
  int entities() const;                 // M: the kept entities of all segments
  int channels() const { return 2 + types; }
  std::string check() const;  // "" when every segment fits the row and every type is < types
};

// out[(r * M + m) * channels + c]: the entity's two values, then the one-hot of its type (of the
// kept entities only, in segment order).
template <class T>
void build_entities(const float* obs, int rows, const EntityLayout& layout, T* out);
// entity_row[r * M + m] = r (the pooling segments), for rows agent rows.
void entity_rows(int rows, int entities, std::vector<int32_t>& out);

struct EncoderConfig {
  int types = 4;
  int hidden = 64;  // per-entity width
  int layers = 2;   // per-entity layers (kernel-1 convolutions), ReLU
  int latent = 16;
  int decoder_hidden = 64;
  // Attention heads pooled beside the mean: each head's softmax over an agent's entities of a
  // learned score weights their features, so a head can single out one entity (the nearest
  // landmark, say), which a mean cannot. 0: the mean alone. Independent of M, like the mean.
  int pool_heads = 0;
  // The VAE's log sigma^2 head and the decoder. Off for an encoder that only feeds a policy or a
  // value (the PPO actor's entity encoder): then encode() leaves logvar invalid and vae_loss must
  // not be called.
  bool vae = true;
};

template <class T>
class EntityEncoder {
 public:
  struct Encoded {
    nn::Var mu, logvar;  // rows x latent
  };
  EntityEncoder() = default;
  EntityEncoder(nn::ParamStore<T>& store, const std::string& name, const EncoderConfig& c,
                rng::StreamKey key);
  static void count(nn::ParamCount<T>& n, const EncoderConfig& c);  // the tensors it adds
  // entities: rows * M x (2 + types); entity_row: the segment of each entity row.
  Encoded encode(nn::Tape<T>& tape, nn::Var entities, std::span<const int32_t> entity_row,
                 int rows) const;
  // Reconstruction MSE of every entity's values + beta * mean KL; z = mu + sigma * eps with eps
  // from key (row r draws as row_offset + r).
  nn::Var vae_loss(nn::Tape<T>& tape, const Encoded& e, nn::Var entities,
                   std::span<const int32_t> entity_row, T beta, rng::StreamKey key,
                   uint64_t row_offset = 0) const;
  // mu of `rows` agent rows without a tape, for acting: the same bits as encode()'s mu. entities:
  // rows * M x (2 + types), each row's M entities consecutive (build_entities); mu: rows x
  // latent. Uses ws slots [slot, slot + 3); no allocation once ws has seen the size. Mean pooling
  // only (pool_heads 0).
  void infer_mu(const T* entities, int rows, int entities_per_row, nn::Workspace<T>& ws,
                size_t slot, T* mu) const;
  const EncoderConfig& config() const { return c_; }

 private:
  EncoderConfig c_;
  std::vector<nn::Linear<T>> per_entity_;
  std::vector<nn::Linear<T>> pool_score_;  // one score per attention head
  nn::Linear<T> mu_, logvar_;
  nn::Mlp<T> decoder_;
};

}  // namespace mf::gacrl
