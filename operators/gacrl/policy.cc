#include "operators/gacrl/policy.h"

#include <cmath>

#include "base/portable_math.h"

namespace mf::gacrl {

namespace {
nn::MlpConfig head_config(const PolicyConfig& c) {
  nn::MlpConfig h;
  h.in = c.encoder.latent + c.message_dim;
  h.hidden = {c.hidden};
  h.out = c.actions;
  h.out_init = nn::Init{nn::InitKind::kOrthogonal, 0.01};
  return h;
}
}  // namespace

template <class T>
void Policy<T>::count(nn::ParamCount<T>& n, const PolicyConfig& c) {
  const int64_t L = c.encoder.latent, D = c.message_dim;
  EntityEncoder<T>::count(n, c.encoder);
  nn::Linear<T>::count(n, L, c.symbols);
  nn::Linear<T>::count(n, c.symbols, D, /*bias=*/false);
  for (int r = 0; r < c.rounds; ++r) {
    nn::Linear<T>::count(n, 2 * D + 2, D);
    if (c.aggregate == Aggregate::kAttention) {
      nn::Linear<T>::count(n, D, D, /*bias=*/false);
      nn::Linear<T>::count(n, D + 2, D, /*bias=*/false);
    }
  }
  nn::Mlp<T>::count(n, head_config(c));
}

template <class T>
Policy<T>::Policy(nn::ParamStore<T>& store, const std::string& name, const PolicyConfig& c,
                  rng::StreamKey key)
    : c_(c), encoder_(store, name + ".encoder", c.encoder, key) {
  const int L = c.encoder.latent, D = c.message_dim;
  speak_ = nn::Linear<T>(store, name + ".speak", L, c.symbols,
                         nn::Init{nn::InitKind::kOrthogonal, 0.01}, key);
  embed_ = nn::Linear<T>(store, name + ".embed", c.symbols, D, nn::Init{}, key, /*bias=*/false);
  const nn::Init relu{nn::InitKind::kOrthogonal, nn::gain_for(nn::Act::kRelu)};
  for (int r = 0; r < c.rounds; ++r) {
    const std::string round = name + ".round" + std::to_string(r);
    rounds_.emplace_back(store, round, 2 * D + 2, D, relu, key);
    if (c.aggregate == Aggregate::kAttention) {  // new names: mean / sum states load unchanged
      query_.emplace_back(store, round + ".query", D, D, nn::Init{}, key, /*bias=*/false);
      key_.emplace_back(store, round + ".key", D + 2, D, nn::Init{}, key, /*bias=*/false);
    }
  }
  head_ = nn::Mlp<T>(store, name + ".policy", head_config(c), key);
}

template <class T>
nn::Var Policy<T>::message_state(nn::Tape<T>& tape, nn::Var messages,
                                 const RadiusGraph& graph) const {
  // Each round: an agent's state and the aggregate of its neighbours' [state, offset] -> state.
  nn::Var state = embed_.forward(tape, messages);
  for (size_t r = 0; r < rounds_.size(); ++r) {
    nn::Var heard;
    if (c_.aggregate == Aggregate::kAttention) {
      // Weights: softmax over the receiver's edges of <query(receiver), key(sender, offset)> /
      // sqrt(D); an agent without edges aggregates zero (segment_sum of nothing).
      const std::span<const int32_t> receivers(graph.receiver());
      const nn::Var per_edge = edge_inputs(tape, state, graph);
      const nn::Var q = tape.gather_rows(query_[r].forward(tape, state), receivers);
      const nn::Var score =
          tape.scale(tape.sum_cols(tape.mul(q, key_[r].forward(tape, per_edge))),
                     static_cast<T>(1.0 / std::sqrt(static_cast<double>(c_.message_dim))));
      const nn::Var w = tape.segment_softmax(score, receivers, graph.rows());
      heard = tape.segment_sum(tape.mul_col(per_edge, w), receivers, graph.rows());
    } else {
      heard = aggregate_neighbours(tape, state, graph, c_.aggregate);
    }
    state = rounds_[r].forward(tape, tape.concat_cols({state, heard}), nn::Act::kRelu);
  }
  return state;
}

template <class T>
typename Policy<T>::Forward Policy<T>::forward(nn::Tape<T>& tape, nn::Var entities,
                                               std::span<const int32_t> entity_row,
                                               const RadiusGraph& graph, T temperature, bool hard,
                                               rng::StreamKey key,
                                               std::span<const uint64_t> row_ids) const {
  Forward f;
  f.encoded = encoder_.encode(tape, entities, entity_row, graph.rows());
  f.message_logits = speak(tape, f.encoded.mu);
  f.messages = tape.gumbel_softmax(f.message_logits, temperature, hard, key, row_ids);
  f.logits = act_logits(tape, f.encoded.mu, message_state(tape, f.messages, graph));
  return f;
}

void pick_actions(nn::ConstRef<float> logits, int first_row, int agents, rng::StreamKey key,
                  bool greedy, int32_t* out) {
  const int A = static_cast<int>(logits.cols());
  for (int k = 0; k < static_cast<int>(logits.rows()); ++k) {
    int pick = 0;
    float mx = logits(k, 0);
    for (int a = 1; a < A; ++a)
      if (logits(k, a) > mx) {
        mx = logits(k, a);
        pick = a;
      }
    if (!greedy) {
      double z = 0.0;
      for (int a = 0; a < A; ++a) z += pmath::exp(static_cast<double>(logits(k, a) - mx));
      const int r = first_row + k;
      const double u =
          key.uniform(static_cast<uint64_t>(r / agents), static_cast<uint64_t>(r % agents), 0) * z;
      double cum = 0.0;
      pick = A - 1;  // the last action absorbs rounding
      for (int a = 0; a < A; ++a) {
        cum += pmath::exp(static_cast<double>(logits(k, a) - mx));
        if (u < cum) {
          pick = a;
          break;
        }
      }
    }
    out[k] = pick;
  }
}

template class Policy<float>;
template class Policy<double>;

}  // namespace mf::gacrl
