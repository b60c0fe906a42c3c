#include "operators/gacrl/critic.h"

#include <algorithm>

namespace mf::gacrl {

namespace {
nn::MlpConfig head_config(const CriticConfig& c) {
  nn::MlpConfig h;
  h.in = 2 * c.embed;
  h.hidden = {c.hidden};
  h.out = 1;
  return h;
}
}  // namespace

template <class T>
void Critic<T>::count(nn::ParamCount<T>& n, const CriticConfig& c) {
  EntityEncoder<T>::count(n, c.encoder);
  nn::Linear<T>::count(n, c.encoder.latent, c.embed);
  nn::Mlp<T>::count(n, head_config(c));
}

template <class T>
Critic<T>::Critic(nn::ParamStore<T>& store, const std::string& name, const CriticConfig& c,
                  rng::StreamKey key)
    : c_(c), encoder_(store, name + ".encoder", c.encoder, key) {
  embed_ = nn::Linear<T>(store, name + ".embed", c.encoder.latent, c.embed,
                         nn::Init{nn::InitKind::kOrthogonal, nn::gain_for(nn::Act::kRelu)}, key);
  head_ = nn::Mlp<T>(store, name + ".value", head_config(c), key);
}

template <class T>
nn::Var Critic<T>::forward(nn::Tape<T>& tape, nn::Var entities, std::span<const int32_t> entity_row,
                           std::span<const int32_t> env_of_row, int envs) const {
  const int rows = static_cast<int>(env_of_row.size());
  const auto enc = encoder_.encode(tape, entities, entity_row, rows);
  const nn::Var own = embed_.forward(tape, enc.mu, nn::Act::kRelu);
  const nn::Var team = tape.gather_rows(tape.segment_mean(own, env_of_row, envs), env_of_row);
  return head_.forward(tape, tape.concat_cols({team, own}));
}

template class Critic<float>;
template class Critic<double>;

void env_rows(int envs, int agents, std::vector<int32_t>& out) {
  out.resize(static_cast<size_t>(envs) * agents);
  for (int e = 0; e < envs; ++e)
    std::fill(out.begin() + static_cast<int64_t>(e) * agents,
              out.begin() + static_cast<int64_t>(e + 1) * agents, e);
}

}  // namespace mf::gacrl
