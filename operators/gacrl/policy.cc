#include "operators/gacrl/policy.h"

#include <cmath>

namespace mf::gacrl {

template <class T>
Policy<T>::Policy(nn::ParamStore<T>& store, const std::string& name, const PolicyConfig& c,
                  rng::StreamKey key)
    : c_(c), encoder_(store, name + ".encoder", c.encoder, key) {
  const int L = c.encoder.latent, D = c.message_dim;
  speak_ = nn::Linear<T>(store, name + ".speak", L, c.symbols,
                         nn::Init{nn::InitKind::kOrthogonal, 0.01}, key);
  embed_ = nn::Linear<T>(store, name + ".embed", c.symbols, D, nn::Init{}, key, /*bias=*/false);
  const nn::Init relu{nn::InitKind::kOrthogonal, nn::gain_for(nn::Act::kRelu)};
  for (int r = 0; r < c.rounds; ++r)
    rounds_.emplace_back(store, name + ".round" + std::to_string(r), 2 * D + 2, D, relu, key);
  nn::MlpConfig h;
  h.in = L + D;
  h.hidden = {c.hidden};
  h.out = c.actions;
  h.out_init = nn::Init{nn::InitKind::kOrthogonal, 0.01};
  head_ = nn::Mlp<T>(store, name + ".policy", h, key);
}

template <class T>
nn::Var Policy<T>::message_state(nn::Tape<T>& tape, nn::Var messages,
                                 const RadiusGraph& graph) const {
  // Each round: an agent's state and the aggregate of its neighbours' [state, offset] -> state.
  nn::Var state = embed_.forward(tape, messages);
  for (const nn::Linear<T>& round : rounds_)
    state = round.forward(
        tape, tape.concat_cols({state, aggregate_neighbours(tape, state, graph, c_.aggregate)}),
        nn::Act::kRelu);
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
      for (int a = 0; a < A; ++a) z += std::exp(static_cast<double>(logits(k, a) - mx));
      const int r = first_row + k;
      const double u =
          key.uniform(static_cast<uint64_t>(r / agents), static_cast<uint64_t>(r % agents), 0) * z;
      double cum = 0.0;
      pick = A - 1;  // the last action absorbs rounding
      for (int a = 0; a < A; ++a) {
        cum += std::exp(static_cast<double>(logits(k, a) - mx));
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
