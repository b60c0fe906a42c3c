#include "operators/gacrl/policy.h"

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
typename Policy<T>::Forward Policy<T>::forward(nn::Tape<T>& tape, nn::Var entities,
                                               std::span<const int32_t> entity_row,
                                               const RadiusGraph& graph, T temperature, bool hard,
                                               rng::StreamKey key,
                                               std::span<const uint64_t> row_ids) const {
  Forward f;
  f.encoded = encoder_.encode(tape, entities, entity_row, graph.rows());
  f.message_logits = speak_.forward(tape, f.encoded.mu);
  f.messages = tape.gumbel_softmax(f.message_logits, temperature, hard, key, row_ids);
  // Each round: an agent's state and the aggregate of its neighbours' [state, offset] -> state.
  nn::Var state = embed_.forward(tape, f.messages);
  for (const nn::Linear<T>& round : rounds_)
    state = round.forward(
        tape, tape.concat_cols({state, aggregate_neighbours(tape, state, graph, c_.aggregate)}),
        nn::Act::kRelu);
  f.logits = head_.forward(tape, tape.concat_cols({f.encoded.mu, state}));
  return f;
}

template class Policy<float>;
template class Policy<double>;

}  // namespace mf::gacrl
