// GACRL's actor as one differentiable function of a batch of agent rows: the entity encoder's mu
// (acting never conditions on the VAE's sampled z), a discrete message per agent (Gumbel-Softmax
// over `symbols`, straight-through when hard, noise keyed by explicit row ids so an update
// reproduces acting's), message embeddings aggregated over the radius graph with the senders'
// offsets for `rounds` rounds, and a softmax policy over the actions from [mu, aggregate state].
#pragma once

#include <span>
#include <string>
#include <vector>

#include "operators/gacrl/entity_encoder.h"
#include "operators/gacrl/radius_graph.h"

namespace mf::gacrl {

struct PolicyConfig {
  EncoderConfig encoder;
  int symbols = 8;       // K
  int message_dim = 16;  // embedding of a symbol, and the width of the aggregate state
  int rounds = 1;
  Aggregate aggregate = Aggregate::kMean;  // kAttention: query / key projections per round
  int hidden = 64;
  int actions = 5;
};

template <class T>
class Policy {
 public:
  struct Forward {
    typename EntityEncoder<T>::Encoded encoded;
    nn::Var message_logits;  // rows x symbols
    nn::Var messages;        // rows x symbols (one-hot when hard)
    nn::Var logits;          // rows x actions
  };
  Policy() = default;
  Policy(nn::ParamStore<T>& store, const std::string& name, const PolicyConfig& c,
         rng::StreamKey key);
  static void count(nn::ParamCount<T>& n, const PolicyConfig& c);  // the tensors it adds
  // entities / entity_row as EntityEncoder::encode for `rows` agent rows (the graph's rows);
  // message noise for row r from key.uniform(row_ids[r], symbol, 0).
  Forward forward(nn::Tape<T>& tape, nn::Var entities, std::span<const int32_t> entity_row,
                  const RadiusGraph& graph, T temperature, bool hard, rng::StreamKey key,
                  std::span<const uint64_t> row_ids) const;
  // The pieces of forward, for the graph's encode -> message_pass -> act chain (forward is
  // exactly their composition). message_logits: speak(mu); state: the aggregated message state.
  nn::Var speak(nn::Tape<T>& tape, nn::Var mu) const { return speak_.forward(tape, mu); }
  // Embeds the messages (rows x symbols, one-hot or soft) and aggregates them over the graph.
  nn::Var message_state(nn::Tape<T>& tape, nn::Var messages, const RadiusGraph& graph) const;
  nn::Var act_logits(nn::Tape<T>& tape, nn::Var mu, nn::Var state) const {
    return head_.forward(tape, tape.concat_cols({mu, state}));
  }
  const EntityEncoder<T>& encoder() const { return encoder_; }
  const PolicyConfig& config() const { return c_; }

 private:
  PolicyConfig c_;
  EntityEncoder<T> encoder_;
  nn::Linear<T> speak_, embed_;
  std::vector<nn::Linear<T>> rounds_;
  std::vector<nn::Linear<T>> query_, key_;  // per round, only for Aggregate::kAttention
  nn::Mlp<T> head_;
};

// One action per policy row (logits: rows x actions): the argmax when greedy, else an inverse-CDF
// draw of softmax(logits) with u = key.uniform(e, i, 0) for global agent row first_row + k =
// e * agents + i, so a block of rows draws exactly what the whole batch would.
void pick_actions(nn::ConstRef<float> logits, int first_row, int agents, rng::StreamKey key,
                  bool greedy, int32_t* out);

}  // namespace mf::gacrl
