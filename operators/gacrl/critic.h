// GACRL's central critic: each agent's observation through its own entity encoder (mu), a
// per-agent embedding, the mean of the embeddings over the agents of the env (the team), and
// V_i = MLP([team, own]). Permutation-invariant in the other agents and independent of N, like
// the actor; a separate parameter set, so the actor and critic updates can run on two cores.
#pragma once

#include <span>
#include <string>
#include <vector>

#include "operators/gacrl/entity_encoder.h"

namespace mf::gacrl {

struct CriticConfig {
  EncoderConfig encoder;
  int embed = 64;
  int hidden = 64;
};

template <class T>
class Critic {
 public:
  Critic() = default;
  Critic(nn::ParamStore<T>& store, const std::string& name, const CriticConfig& c,
         rng::StreamKey key);
  static void count(nn::ParamCount<T>& n, const CriticConfig& c);  // the tensors it adds
  // entities / entity_row for envs * agents agent rows (row e * N + i); env_of_row[r] = r / N.
  // Returns values, rows x 1.
  nn::Var forward(nn::Tape<T>& tape, nn::Var entities, std::span<const int32_t> entity_row,
                  std::span<const int32_t> env_of_row, int envs) const;

 private:
  CriticConfig c_;
  EntityEncoder<T> encoder_;
  nn::Linear<T> embed_;
  nn::Mlp<T> head_;
};

// env_of_row[e * agents + i] = e.
void env_rows(int envs, int agents, std::vector<int32_t>& out);

}  // namespace mf::gacrl
