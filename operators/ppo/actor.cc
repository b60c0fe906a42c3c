#include "operators/ppo/actor.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "operators/rl/minibatch.h"
#include "operators/rl/norm_state.h"

namespace mf::ppo {

namespace {

nn::MlpConfig actor_mlp(const PpoConfig& c, int in, int actions) {
  nn::MlpConfig m;
  m.in = in;
  m.hidden.assign(static_cast<size_t>(c.actor_net.layers), c.actor_net.hidden);
  m.out = actions;
  m.act = nn::Act::kRelu;
  m.out_act = nn::Act::kNone;
  m.hidden_init = {nn::InitKind::kOrthogonal, 0.0};  // gain sqrt(2) for ReLU
  m.out_init = {nn::InitKind::kOrthogonal, c.policy_out_gain};
  return m;
}

nn::AdamConfig adam(double lr, double eps) {
  nn::AdamConfig a;
  a.lr = lr;
  a.eps = eps;
  return a;
}

}  // namespace

nn::NetworkBytes PpoActor::bytes_for(const PpoConfig& c, const TaskShape& s) {
  nn::ParamCount<float> n;
  const int in = actor_input_dim(c, s);
  if (c.feature_norm) nn::LayerNorm<float>::count(n, in);
  nn::Mlp<float>::count(n, actor_mlp(c, in, s.actions));
  // Values, gradients, Adam's m and v; the state holds the values and the moments.
  return {n.bytes(4), n.saved_bytes(3)};
}

PpoActor::PpoActor(const PpoConfig& config, const TaskShape& shape, uint64_t seed)
    : config_(config),
      shape_(shape),
      in_dim_(actor_input_dim(config, shape)),
      in_ln_(config.feature_norm ? std::optional<nn::LayerNorm<float>>(std::in_place, store_,
                                                                       "actor.in_ln", in_dim_)
                                 : std::nullopt),
      net_(store_, "actor", actor_mlp(config, in_dim_, shape.actions),
           rng::StreamKey::make(seed, rng::stream_id("ppo.actor.init"), 0, 0)),
      opt_(store_, adam(config.lr_actor, config.adam_eps)),
      in_norm_(in_dim_, rl::RunningNormOptions::obs_norm()),
      in_pending_(in_dim_, rl::RunningNormOptions::obs_norm()) {}

nn::CMatMap<float> PpoActor::logits_rows(int begin, int end, const float* input,
                                         nn::Workspace<float>& ws) const {
  const size_t n_in = static_cast<size_t>(end - begin) * in_dim_;
  const float* src = input + static_cast<size_t>(begin) * in_dim_;
  // Slots 0 and 1 of ws are the Mlp's; slot 2 holds the normalised input, slot 4 the
  // LayerNorm output.
  const float* xin = config_.normalize_inputs ? normalized(src, end - begin, ws.get(2, n_in)) : src;
  if (in_ln_) {  // slot 4: the LayerNorm output
    float* y = ws.get(4, n_in);
    in_ln_->infer(nn::CMatMap<float>(xin, end - begin, in_dim_),
                  nn::MatMap<float>(y, end - begin, in_dim_));
    xin = y;
  }
  nn::CMatMap<float> x(xin, end - begin, in_dim_);
  return net_.infer(x, ws);
}

void PpoActor::act_rows(int begin, int end, const float* input, rng::StreamKey key, bool greedy,
                        int32_t* actions, float* log_probs, nn::Workspace<float>& ws) const {
  if (end <= begin) return;
  nn::CMatMap<float> logits = logits_rows(begin, end, input, ws);
  const int a_n = shape_.actions, n = shape_.agents;
  constexpr int kMaxActions = 32;
  double lp[kMaxActions];
  for (int k = 0; k < end - begin; ++k) {
    const float* l = logits.data() + static_cast<size_t>(k) * a_n;
    float mx = l[0];
    for (int a = 1; a < a_n; ++a) mx = std::max(mx, l[a]);
    double z = 0.0;
    for (int a = 0; a < a_n; ++a) z += std::exp(static_cast<double>(l[a] - mx));
    const double log_z = std::log(z);
    for (int a = 0; a < a_n; ++a) lp[a] = static_cast<double>(l[a] - mx) - log_z;
    int pick = 0;
    if (greedy) {
      for (int a = 1; a < a_n; ++a)
        if (l[a] > l[pick]) pick = a;
    } else {
      const int r = begin + k;
      const double u = key.uniform(static_cast<uint64_t>(r / n), static_cast<uint64_t>(r % n), 0);
      double cum = 0.0;
      pick = a_n - 1;  // the last action absorbs rounding
      for (int a = 0; a < a_n; ++a) {
        cum += std::exp(lp[a]);
        if (u < cum) {
          pick = a;
          break;
        }
      }
    }
    actions[begin + k] = pick;
    if (log_probs) log_probs[begin + k] = static_cast<float>(lp[pick]);
  }
}

ActorStats PpoActor::compute_gradients(const float* input, int rows, const int32_t* actions,
                                       const float* old_log_probs, const float* advantages) {
  store_.zero_grad();
  tape_.reset();
  nn::Tape<float>& t = tape_;
  const auto clip = static_cast<float>(config_.clip);
  const float* xin = normalized(input, rows, mb_norm_.ensure(static_cast<size_t>(rows) * in_dim_));
  nn::Var x = t.input(nn::CMatMap<float>(xin, rows, in_dim_));
  if (in_ln_) x = in_ln_->forward(t, x);
  nn::Var logits = net_.forward(t, x);
  std::span<const int32_t> acts(actions, static_cast<size_t>(rows));
  nn::Var logp = t.categorical_log_prob(logits, acts);
  nn::Var old = t.input(nn::CMatMap<float>(old_log_probs, rows, 1));
  nn::Var adv = t.input(nn::CMatMap<float>(advantages, rows, 1));
  nn::Var ratio = t.exp(t.sub(logp, old));
  nn::Var s1 = t.mul(ratio, adv);
  nn::Var s2 = t.mul(t.clamp(ratio, 1.0f - clip, 1.0f + clip), adv);
  nn::Var policy_loss = t.scale(t.mean(t.minimum(s1, s2)), -1.0f);
  nn::Var entropy = t.mean(t.categorical_entropy(logits));
  nn::Var loss = t.sub(policy_loss, t.scale(entropy, static_cast<float>(config_.entropy_coef)));
  t.backward(loss);

  ActorStats st;
  st.policy_loss = t.scalar(policy_loss);
  st.entropy = t.scalar(entropy);
  auto lp = t.value(logp);
  auto rv = t.value(ratio);
  double kl = 0.0, clipped = 0.0;
  for (int r = 0; r < rows; ++r) {
    kl += static_cast<double>(old_log_probs[r]) - lp(r, 0);
    clipped += std::abs(rv(r, 0) - 1.0f) > clip ? 1.0 : 0.0;
  }
  st.approx_kl = rows ? kl / rows : 0.0;
  st.clip_fraction = rows ? clipped / rows : 0.0;
  st.minibatches = 1;
  return st;
}

double PpoActor::apply_gradients() {
  const double norm = nn::grad_norm(store_);
  const double coef =
      config_.max_grad_norm > 0 ? nn::clip_coefficient(norm, config_.max_grad_norm) : 1.0;
  opt_.step(static_cast<float>(coef));
  return norm;
}

ActorStats PpoActor::train(rl::RolloutBuffer& buffer, uint64_t seed, uint64_t update) {
  const int64_t samples = buffer.samples();
  ActorStats total;
  if (samples == 0) return total;
  if (!sampler_ || sampler_->samples() != samples ||
      sampler_->minibatch_count() != config_.minibatches)
    sampler_.emplace(samples, config_.minibatches);
  const size_t max_rows = static_cast<size_t>(sampler_->max_minibatch_size());
  float* in = mb_input_.ensure(max_rows * in_dim_);
  float* logp = mb_logp_.ensure(max_rows);
  float* adv = mb_adv_.ensure(max_rows);
  int32_t* act = mb_actions_.ensure(max_rows);
  for (int epoch = 0; epoch < config_.epochs; ++epoch) {
    sampler_->shuffle(seed, update, static_cast<uint64_t>(epoch));
    for (int m = 0; m < sampler_->minibatch_count(); ++m) {
      std::span<const int32_t> idx = sampler_->minibatch(m);
      rl::gather_rows(buffer.obs(0), in_dim_, idx, in);
      rl::gather_rows(buffer.log_probs(0), 1, idx, logp);
      rl::gather_rows(buffer.advantages(), 1, idx, adv);
      rl::gather_rows(buffer.actions(0), 1, idx, act);
      ActorStats st = compute_gradients(in, static_cast<int>(idx.size()), act, logp, adv);
      st.grad_norm = apply_gradients();
      total.policy_loss += st.policy_loss;
      total.entropy += st.entropy;
      total.approx_kl += st.approx_kl;
      total.clip_fraction += st.clip_fraction;
      total.grad_norm += st.grad_norm;
      total.minibatches += 1;
    }
  }
  if (total.minibatches > 0) {
    const double k = static_cast<double>(total.minibatches);
    total.policy_loss /= k;
    total.entropy /= k;
    total.approx_kl /= k;
    total.clip_fraction /= k;
    total.grad_norm /= k;
  }
  return total;
}

void PpoActor::save_state(StateDict& dict, std::string_view prefix) const {
  store_.save(dict, std::string(prefix) + "params/");
  opt_.save(dict, std::string(prefix) + "opt/");
  save_norm(in_norm_, dict, std::string(prefix) + "input_norm/");
}

Status PpoActor::load_state(const StateDict& dict, std::string_view prefix) {
  Status s = load_norm(in_norm_, dict, std::string(prefix) + "input_norm/");
  if (!s.ok()) return s;
  s = store_.load(dict, std::string(prefix) + "params/");
  if (!s.ok()) return s;
  return opt_.load(dict, std::string(prefix) + "opt/");
}

const float* PpoActor::normalized(const float* input, int64_t rows, float* scratch) const {
  if (!config_.normalize_inputs) return input;
  in_norm_.normalize(input, scratch, rows);
  return scratch;
}

void PpoActor::observe_inputs(const float* input, int64_t rows) {
  if (config_.normalize_inputs) in_pending_.update(input, rows);
}

void PpoActor::commit_input_stats() {
  if (!config_.normalize_inputs) return;
  in_norm_.merge(in_pending_);
  in_pending_.reset();
}

}  // namespace mf::ppo
