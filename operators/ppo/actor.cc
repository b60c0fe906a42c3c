#include "operators/ppo/actor.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <string>

#include "base/portable_math.h"
#include "operators/rl/minibatch.h"
#include "operators/rl/norm_state.h"

namespace mf::ppo {

namespace {

// The MLP's input width: the observation (+ id), or the entity encoder's mu (+ id).
int mlp_input_dim(const PpoConfig& c, const TaskShape& s) {
  if (!c.actor_entities) return actor_input_dim(c, s);
  return c.actor_entities->encoder.latent + (c.actor_agent_id ? s.agents : 0);  // mu, id
}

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

// One env block of the update (update_blocks > 1): its tape, gradient buffer, scratch and the
// sums of its rows' statistics.
struct PpoActor::Block {
  explicit Block(const nn::ParamStore<float>& store) : grads(store) {}
  nn::Tape<float> tape;
  nn::GradBuffer<float> grads;
  nn::Buffer<float> norm, in, logp, adv, ent;
  nn::Buffer<int32_t> act;
  enum Sum { kPolicy, kEntropy, kKl, kClipped };
  std::array<double, 4> sums{};  // over the block's rows, by Sum
};

nn::NetworkBytes PpoActor::bytes_for(const PpoConfig& c, const TaskShape& s) {
  nn::ParamCount<float> n;
  const int in = actor_input_dim(c, s);
  if (c.feature_norm) nn::LayerNorm<float>::count(n, in);
  if (c.actor_entities) gacrl::EntityInput::count(n, *c.actor_entities);
  nn::Mlp<float>::count(n, actor_mlp(c, mlp_input_dim(c, s), s.actions));
  // Values, gradients, Adam's m and v (and a gradient buffer per update block); the state holds
  // the values and the moments.
  return {n.bytes(4 + (c.update_blocks > 1 ? c.update_blocks : 0)), n.saved_bytes(3)};
}

int64_t PpoActor::allocated_bytes() const {
  return store_.allocated_bytes() + opt_.allocated_bytes() + blocks_.grad_bytes();
}

PpoActor::PpoActor(const PpoConfig& config, const TaskShape& shape, uint64_t seed)
    : config_(config),
      shape_(shape),
      in_dim_(actor_input_dim(config, shape)),
      in_ln_(config.feature_norm ? std::optional<nn::LayerNorm<float>>(std::in_place, store_,
                                                                       "actor.in_ln", in_dim_)
                                 : std::nullopt),
      // The agent id, when there is one, follows the observation and is passed through.
      entities_(config.actor_entities
                    ? std::optional<gacrl::EntityInput>(
                          std::in_place, store_, "actor.encoder", *config.actor_entities, in_dim_,
                          shape.obs_dim, config.actor_agent_id ? shape.agents : 0,
                          rng::StreamKey::make(seed, rng::stream_id("ppo.actor.init"), 0, 0))
                    : std::nullopt),
      net_(store_, "actor", actor_mlp(config, mlp_input_dim(config, shape), shape.actions),
           rng::StreamKey::make(seed, rng::stream_id("ppo.actor.init"), 0, 0)),
      opt_(store_, adam(config.lr_actor, config.adam_eps)),
      in_norm_(in_dim_, rl::RunningNormOptions::obs_norm()),
      in_pending_(in_dim_, rl::RunningNormOptions::obs_norm()) {
  blocks_.make(config_.update_blocks, store_, [this](int k) { compute_block(k); });
}

PpoActor::~PpoActor() = default;

void PpoActor::set_ranks(int rank, int size, Collective::Channel* channel) {
  blocks_.set_ranks(rank, size, channel);
}

nn::CMatMap<float> PpoActor::logits_rows(int begin, int end, const float* input,
                                         nn::Workspace<float>& ws) const {
  const size_t n_in = static_cast<size_t>(end - begin) * in_dim_;
  const float* src = input + static_cast<size_t>(begin) * in_dim_;
  // Slots 0 and 1 of ws are the Mlp's; slot 2 holds the normalised input, slot 4 the
  // LayerNorm output.
  if (entities_) {  // slots 5-10: the entity input
    const int rows = end - begin;
    return net_.infer(
        nn::CMatMap<float>(entities_->infer(src, rows, ws, 5), rows, entities_->out_dim()), ws);
  }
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
                        int32_t* actions, float* log_probs, nn::Workspace<float>& ws,
                        int first_env) const {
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
    for (int a = 0; a < a_n; ++a) z += pmath::exp(static_cast<double>(l[a] - mx));
    const double log_z = pmath::log(z);
    for (int a = 0; a < a_n; ++a) lp[a] = static_cast<double>(l[a] - mx) - log_z;
    int pick = 0;
    if (greedy) {
      for (int a = 1; a < a_n; ++a)
        if (l[a] > l[pick]) pick = a;
    } else {
      const int r = begin + k;
      const double u =
          key.uniform(static_cast<uint64_t>(first_env + r / n), static_cast<uint64_t>(r % n), 0);
      double cum = 0.0;
      pick = a_n - 1;  // the last action absorbs rounding
      for (int a = 0; a < a_n; ++a) {
        cum += pmath::exp(lp[a]);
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

PpoActor::RowTerms PpoActor::row_terms(nn::Tape<float>& t, const float* input, int rows,
                                       const int32_t* actions, const float* old_log_probs,
                                       const float* advantages, float* norm_scratch,
                                       float* entity_scratch) const {
  const auto clip = static_cast<float>(config_.clip);
  nn::Var x;
  if (entities_) {
    x = entities_->forward(t, input, rows, entity_scratch);
  } else {
    const float* xin = normalized(input, rows, norm_scratch);
    x = t.view(xin, rows, in_dim_);  // the minibatch buffers outlive the backward pass
    if (in_ln_) x = in_ln_->forward(t, x);
  }
  nn::Var logits = net_.forward(t, x);
  std::span<const int32_t> acts(actions, static_cast<size_t>(rows));
  RowTerms r;
  r.logp = t.categorical_log_prob(logits, acts);
  nn::Var old = t.view(old_log_probs, rows, 1);
  nn::Var adv = t.view(advantages, rows, 1);
  r.ratio = t.exp(t.sub(r.logp, old));
  nn::Var s1 = t.mul(r.ratio, adv);
  nn::Var s2 = t.mul(t.clamp(r.ratio, 1.0f - clip, 1.0f + clip), adv);
  r.surrogate = t.minimum(s1, s2);
  r.entropy = t.categorical_entropy(logits);
  return r;
}

size_t PpoActor::entity_floats(int64_t rows) const {
  return entities_ ? entities_->scratch_floats(rows) : 0;
}

void PpoActor::add_kl_and_clipped(const nn::Tape<float>& t, const RowTerms& terms, int rows,
                                  const float* old_log_probs, double* kl, double* clipped) const {
  const auto clip = static_cast<float>(config_.clip);
  auto lp = t.value(terms.logp);
  auto rv = t.value(terms.ratio);
  for (int r = 0; r < rows; ++r) {
    *kl += static_cast<double>(old_log_probs[r]) - lp(r, 0);
    *clipped += std::abs(rv(r, 0) - 1.0f) > clip ? 1.0 : 0.0;
  }
}

ActorStats PpoActor::compute_gradients(const float* input, int rows, const int32_t* actions,
                                       const float* old_log_probs, const float* advantages) {
  store_.zero_grad();
  tape_.reset();
  if (entities_) entities_->reserve(rows);
  nn::Tape<float>& t = tape_;
  const RowTerms terms = row_terms(t, input, rows, actions, old_log_probs, advantages,
                                   mb_norm_.ensure(static_cast<size_t>(rows) * in_dim_),
                                   mb_ent_.ensure(entity_floats(rows)));
  nn::Var policy_loss = t.scale(t.mean(terms.surrogate), -1.0f);
  nn::Var entropy = t.mean(terms.entropy);
  nn::Var loss = t.sub(policy_loss, t.scale(entropy, static_cast<float>(config_.entropy_coef)));
  t.backward(loss);

  ActorStats st;
  st.policy_loss = t.scalar(policy_loss);
  st.entropy = t.scalar(entropy);
  double kl = 0.0, clipped = 0.0;
  add_kl_and_clipped(t, terms, rows, old_log_probs, &kl, &clipped);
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

// The loss of compute_gradients on block k's rows of the current minibatch, each row's terms
// over the whole minibatch's `minibatch_rows` (so that the blocks' gradients add up to the
// minibatch's), into the block's own gradient buffer.
void PpoActor::compute_block(int k) {
  rl::RolloutBuffer& buffer = blocks_.rollout();
  const int64_t minibatch_rows = blocks_.minibatch_rows();
  Block& b = blocks_.block(k);
  b.grads.zero();
  b.sums.fill(0.0);
  const std::span<const int32_t> idx = blocks_.rows(k);
  const int rows = static_cast<int>(idx.size());
  if (rows == 0) return;
  const size_t n = idx.size();
  float* in = b.in.ensure(n * in_dim_);
  float* logp_old = b.logp.ensure(n);
  float* adv = b.adv.ensure(n);
  int32_t* act = b.act.ensure(n);
  rl::gather_rows(buffer.obs(0), in_dim_, idx, in);
  rl::gather_rows(buffer.log_probs(0), 1, idx, logp_old);
  rl::gather_rows(buffer.advantages(), 1, idx, adv);
  rl::gather_rows(buffer.actions(0), 1, idx, act);
  nn::Tape<float>& t = b.tape;
  t.reset();
  const RowTerms terms = row_terms(t, in, rows, act, logp_old, adv, b.norm.ensure(n * in_dim_),
                                   b.ent.ensure(entity_floats(rows)));
  const auto inv_m = static_cast<float>(1.0 / static_cast<double>(minibatch_rows));
  nn::Var surrogate = t.sum(terms.surrogate);
  nn::Var entropy = t.sum(terms.entropy);
  nn::Var loss = t.sub(t.scale(surrogate, -inv_m),
                       t.scale(entropy, static_cast<float>(config_.entropy_coef) * inv_m));
  t.backward(loss, 1.0f, &b.grads);
  b.sums[Block::kPolicy] = -static_cast<double>(t.scalar(surrogate));
  b.sums[Block::kEntropy] = t.scalar(entropy);
  add_kl_and_clipped(t, terms, rows, logp_old, &b.sums[Block::kKl], &b.sums[Block::kClipped]);
}

// Sums of the minibatches' statistics; train() averages them.
ActorStats PpoActor::train_in_blocks(rl::RolloutBuffer& buffer, uint64_t seed, uint64_t update,
                                     const BlockRunner& run) {
  ActorStats total;
  for (int epoch = 0; epoch < config_.epochs; ++epoch) {
    sampler_->shuffle(seed, update, static_cast<uint64_t>(epoch));
    for (int m = 0; m < sampler_->minibatch_count(); ++m) {
      std::span<const int32_t> idx = sampler_->minibatch(m);
      blocks_.run_minibatch(idx, buffer, sampler_->max_minibatch_size(), run);
      store_.reduce_grads(blocks_.grads());
      const auto rows = static_cast<int64_t>(idx.size());
      double policy = 0.0, entropy = 0.0, kl = 0.0, clipped = 0.0;
      for (const auto& b : blocks_.blocks()) {  // in block order
        policy += b->sums[Block::kPolicy];
        entropy += b->sums[Block::kEntropy];
        kl += b->sums[Block::kKl];
        clipped += b->sums[Block::kClipped];
      }
      const double n = static_cast<double>(rows);
      total.policy_loss += policy / n;
      total.entropy += entropy / n;
      total.approx_kl += kl / n;
      total.clip_fraction += clipped / n;
      total.grad_norm += apply_gradients();
      total.minibatches += 1;
    }
  }
  return total;
}

ActorStats PpoActor::train(rl::RolloutBuffer& buffer, uint64_t seed, uint64_t update,
                           const BlockRunner& run) {
  const int64_t samples = buffer.samples();
  ActorStats total;
  if (samples == 0) return total;
  if (!sampler_ || sampler_->samples() != samples ||
      sampler_->minibatch_count() != config_.minibatches)
    sampler_.emplace(samples, config_.minibatches);
  if (entities_) entities_->reserve(sampler_->max_minibatch_size());
  if (config_.update_blocks > 1) {
    total = train_in_blocks(buffer, seed, update, run);
  } else {
    train_one_tape(buffer, seed, update, total);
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

void PpoActor::train_one_tape(rl::RolloutBuffer& buffer, uint64_t seed, uint64_t update,
                              ActorStats& total) {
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
