#include "operators/gacrl/actor_learner.h"

#include <algorithm>
#include <cstring>

namespace mf::gacrl {

nn::NetworkBytes ActorLearner::bytes_for(const ActorConfig& c) {
  nn::ParamCount<float> n;
  Policy<float>::count(n, c.policy);
  // Values, gradients, Adam's m and v; the state holds the values and the moments.
  return {n.bytes(4), n.saved_bytes(3)};
}

ActorLearner::ActorLearner(const ActorConfig& c, uint64_t seed)
    : c_(c),
      policy_(store_, "actor", c.policy,
              rng::StreamKey::make(seed, rng::stream_id("gacrl.actor.init"), 0, 0)),
      adam_(store_, nn::AdamConfig{c.lr}) {}

void ActorLearner::prepare(const float* obs, std::span<const int32_t> units, int unit_base,
                           int agents) {
  const int N = agents, w = c_.layout.obs_width, M = c_.layout.entities();
  const int R = static_cast<int>(units.size()) * N;
  obs_rows_.resize(static_cast<size_t>(R) * w);
  positions_.resize(static_cast<size_t>(R) * 2);
  ids_.resize(static_cast<size_t>(R));
  for (size_t k = 0; k < units.size(); ++k) {
    const int u = units[k];
    std::memcpy(obs_rows_.data() + k * N * w, obs + static_cast<int64_t>(u - unit_base) * N * w,
                sizeof(float) * N * w);
    for (int i = 0; i < N; ++i) {
      const size_t r = k * N + static_cast<size_t>(i);
      positions_[2 * r] = obs_rows_[r * w + c_.position_offset];
      positions_[2 * r + 1] = obs_rows_[r * w + c_.position_offset + 1];
      ids_[r] = static_cast<uint64_t>(u) * N + static_cast<uint64_t>(i);  // t * E * N + e * N + i
    }
  }
  entities_.resize(static_cast<size_t>(R) * M * c_.layout.channels());
  build_entities(obs_rows_.data(), R, c_.layout, entities_.data());
  entity_rows(R, M, entity_row_);
  graph_.build(positions_.data(), static_cast<int>(units.size()), N, c_.radius);
}

void ActorLearner::act(const float* obs, int envs, int agents, int step, double temperature,
                       rng::StreamKey message_key, rng::StreamKey action_key, bool greedy,
                       int32_t* actions, float* log_probs) {
  all_units_.resize(static_cast<size_t>(envs));
  for (int e = 0; e < envs; ++e) all_units_[static_cast<size_t>(e)] = step * envs + e;
  prepare(obs, all_units_, step * envs, agents);
  const int R = envs * agents, M = c_.layout.entities();
  tape_.reset();
  const auto f =
      policy_.forward(tape_, tape_.view(entities_.data(), R * M, c_.layout.channels()), entity_row_,
                      graph_, static_cast<float>(temperature), true, message_key, ids_);
  pick_actions(tape_.value(f.logits), 0, agents, action_key, greedy, actions);
  const std::span<const int32_t> out(actions, static_cast<size_t>(R));
  const auto logp = tape_.value(tape_.categorical_log_prob(f.logits, out));
  for (int r = 0; r < R; ++r) log_probs[r] = logp(r, 0);
}

ActorStats ActorLearner::train(const RolloutView& ro, double temperature,
                               rng::StreamKey message_key, uint64_t seed, uint64_t update) {
  const int N = ro.agents, units = ro.steps * ro.envs, M = c_.layout.entities();
  if (!sampler_ || sampler_->samples() != units) sampler_.emplace(units, c_.minibatches);
  ActorStats s;
  for (int epoch = 0; epoch < c_.epochs; ++epoch) {
    sampler_->shuffle(seed, update, static_cast<uint64_t>(epoch));
    for (int m = 0; m < sampler_->minibatch_count(); ++m) {
      const auto mb = sampler_->minibatch(m);
      prepare(ro.obs, mb, 0, N);
      const int R = static_cast<int>(mb.size()) * N;
      actions_.resize(static_cast<size_t>(R));
      adv_.resize(static_cast<size_t>(R));
      old_logp_.resize(static_cast<size_t>(R));
      for (size_t k = 0; k < mb.size(); ++k)
        for (int i = 0; i < N; ++i) {
          const size_t r = k * N + static_cast<size_t>(i);
          const int64_t src = static_cast<int64_t>(mb[k]) * N + i;
          actions_[r] = ro.actions[src];
          adv_[r] = ro.advantages[src];
          old_logp_[r] = ro.log_probs[src];
        }
      tape_.reset();
      const nn::Var ent = tape_.view(entities_.data(), R * M, c_.layout.channels());
      const auto f = policy_.forward(tape_, ent, entity_row_, graph_,
                                     static_cast<float>(temperature), true, message_key, ids_);
      const nn::Var logp = tape_.categorical_log_prob(f.logits, actions_);
      const nn::Var old = tape_.view(old_logp_.data(), R, 1);
      const nn::Var adv = tape_.view(adv_.data(), R, 1);
      const nn::Var ratio = tape_.exp(tape_.sub(logp, old));
      const auto clip = static_cast<float>(c_.clip);
      const nn::Var surr = tape_.minimum(tape_.mul(ratio, adv),
                                         tape_.mul(tape_.clamp(ratio, 1 - clip, 1 + clip), adv));
      const nn::Var policy_loss = tape_.scale(tape_.mean(surr), -1.0f);
      const nn::Var entropy = tape_.mean(tape_.categorical_entropy(f.logits));
      const auto vae_key = rng::StreamKey::make(seed, rng::stream_id("gacrl.vae"), update,
                                                static_cast<uint64_t>(epoch) * 1024 + m);
      const nn::Var vae = policy_.encoder().vae_loss(tape_, f.encoded, ent, entity_row_,
                                                     static_cast<float>(c_.beta), vae_key);
      const nn::Var loss = tape_.add(
          tape_.sub(policy_loss, tape_.scale(entropy, static_cast<float>(c_.entropy_coef))),
          tape_.scale(vae, static_cast<float>(c_.vae_coef)));
      store_.zero_grad();
      tape_.backward(loss);
      const double norm = nn::grad_norm(store_);
      adam_.step(static_cast<float>(
          c_.max_grad_norm > 0 ? nn::clip_coefficient(norm, c_.max_grad_norm) : 1.0));
      s.policy_loss += tape_.scalar(policy_loss);
      s.entropy += tape_.scalar(entropy);
      s.vae_loss += tape_.scalar(vae);
      s.grad_norm += norm;
      const auto lp = tape_.value(logp);
      double kl = 0;
      for (int r = 0; r < R; ++r) kl += old_logp_[static_cast<size_t>(r)] - lp(r, 0);
      s.approx_kl += kl / R;
      ++s.minibatches;
    }
  }
  const double n = std::max<int64_t>(1, s.minibatches);
  s.policy_loss /= n;
  s.entropy /= n;
  s.vae_loss /= n;
  s.approx_kl /= n;
  s.grad_norm /= n;
  return s;
}

void ActorLearner::save_state(StateDict& dict) const {
  store_.save(dict, "params/");
  adam_.save(dict, "opt/");
}

Status ActorLearner::load_state(const StateDict& dict) {
  MF_RETURN_IF_ERROR(store_.load(dict, "params/"));
  return adam_.load(dict, "opt/");
}

}  // namespace mf::gacrl
