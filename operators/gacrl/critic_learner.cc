#include "operators/gacrl/critic_learner.h"

#include <algorithm>
#include <cstring>

#include "operators/rl/norm_state.h"

namespace mf::gacrl {

nn::NetworkBytes CriticLearner::bytes_for(const CriticLearnerConfig& c) {
  nn::ParamCount<float> n;
  Critic<float>::count(n, c.critic);
  // Values, gradients, Adam's m and v; the state holds the values and the moments.
  return {n.bytes(4), n.saved_bytes(3)};
}

CriticLearner::CriticLearner(const CriticLearnerConfig& c, uint64_t seed)
    : c_(c),
      critic_(store_, "critic", c.critic,
              rng::StreamKey::make(seed, rng::stream_id("gacrl.critic.init"), 0, 0)),
      adam_(store_, nn::AdamConfig{c.lr}),
      norm_(1, rl::RunningNormOptions::value_norm()) {}

void CriticLearner::values(const float* obs, int envs, int agents, float* out,
                           ValueWorkspace& ws) const {
  const int R = envs * agents, M = c_.layout.entities();
  ws.entities.resize(static_cast<size_t>(R) * M * c_.layout.channels());
  build_entities(obs, R, c_.layout, ws.entities.data());
  entity_rows(R, M, ws.entity_row);
  env_rows(envs, agents, ws.env_row);
  ws.tape.reset();
  const nn::Var v =
      critic_.forward(ws.tape, ws.tape.view(ws.entities.data(), R * M, c_.layout.channels()),
                      ws.entity_row, ws.env_row, envs);
  const auto val = ws.tape.value(v);
  for (int r = 0; r < R; ++r) out[r] = val(r, 0);
}

CriticStats CriticLearner::train(const ValueRolloutView& ro, uint64_t seed, uint64_t update) {
  const int N = ro.agents, units = ro.steps * ro.envs, w = c_.layout.obs_width;
  const int M = c_.layout.entities();
  CriticStats s;
  if (units == 0) return s;
  const int64_t samples = static_cast<int64_t>(units) * N;
  if (c_.value_norm) norm_.update(ro.returns, samples);
  if (!sampler_ || sampler_->samples() != units || sampler_->minibatch_count() != c_.minibatches)
    sampler_.emplace(units, c_.minibatches);
  ValueWorkspace& ws = ws_;
  for (int epoch = 0; epoch < c_.epochs; ++epoch) {
    // Its own stream, so actor and critic minibatches are independent draws.
    sampler_->shuffle(seed ^ rng::stream_id("gacrl.critic.minibatch"), update,
                      static_cast<uint64_t>(epoch));
    for (int m = 0; m < sampler_->minibatch_count(); ++m) {
      const auto mb = sampler_->minibatch(m);
      const int U = static_cast<int>(mb.size()), R = U * N;
      obs_rows_.resize(static_cast<size_t>(R) * w);
      targets_.resize(static_cast<size_t>(R));
      for (int k = 0; k < U; ++k) {
        const int64_t src = static_cast<int64_t>(mb[static_cast<size_t>(k)]) * N;
        std::memcpy(obs_rows_.data() + static_cast<int64_t>(k) * N * w, ro.obs + src * w,
                    sizeof(float) * N * w);
        std::copy(ro.returns + src, ro.returns + src + N, targets_.begin() + k * N);
      }
      if (c_.value_norm) norm_.normalize(targets_.data(), targets_.data(), R);
      ws.entities.resize(static_cast<size_t>(R) * M * c_.layout.channels());
      build_entities(obs_rows_.data(), R, c_.layout, ws.entities.data());
      entity_rows(R, M, ws.entity_row);
      env_rows(U, N, ws.env_row);
      nn::Tape<float>& t = ws.tape;
      t.reset();
      const nn::Var v = critic_.forward(t, t.view(ws.entities.data(), R * M, c_.layout.channels()),
                                        ws.entity_row, ws.env_row, U);
      const nn::Var target = t.view(targets_.data(), R, 1);
      const nn::Var loss = c_.huber_delta > 0
                               ? t.huber_loss(v, target, static_cast<float>(c_.huber_delta))
                               : t.mse_loss(v, target);
      store_.zero_grad();
      t.backward(loss);
      const double norm = nn::grad_norm(store_);
      adam_.step(static_cast<float>(
          c_.max_grad_norm > 0 ? nn::clip_coefficient(norm, c_.max_grad_norm) : 1.0));
      s.value_loss += t.scalar(loss);
      s.grad_norm += norm;
      ++s.minibatches;
    }
  }
  const double n = std::max<int64_t>(1, s.minibatches);
  s.value_loss /= n;
  s.grad_norm /= n;
  return s;
}

void CriticLearner::save_state(StateDict& dict) const {
  store_.save(dict, "params/");
  adam_.save(dict, "opt/");
  rl::save_norm(norm_, dict, "value_norm/");
}

Status CriticLearner::load_state(const StateDict& dict) {
  MF_RETURN_IF_ERROR(store_.load(dict, "params/"));
  MF_RETURN_IF_ERROR(adam_.load(dict, "opt/"));
  return rl::load_norm(norm_, dict, "value_norm/");
}

}  // namespace mf::gacrl
