#include "operators/ppo/critic.h"

#include <array>
#include <cstdio>
#include <string>

#include "operators/rl/norm_state.h"

namespace mf::ppo {

namespace {

nn::MlpConfig critic_mlp(const PpoConfig& c, int in) {
  nn::MlpConfig m;
  m.in = in;
  m.hidden.assign(static_cast<size_t>(c.critic_net.layers), c.critic_net.hidden);
  m.out = 1;
  m.act = nn::Act::kRelu;
  m.out_act = nn::Act::kNone;
  m.hidden_init = {nn::InitKind::kOrthogonal, 0.0};
  m.out_init = {nn::InitKind::kOrthogonal, 1.0};
  return m;
}

nn::AdamConfig adam(double lr, double eps) {
  nn::AdamConfig a;
  a.lr = lr;
  a.eps = eps;
  return a;
}

// Elementwise Huber loss of err with threshold d, written as a * (err - a / 2) with
// a = clamp(err, -d, d): 0.5 err^2 inside, d (|err| - d/2) outside, derivative a.
nn::Var huber_elementwise(nn::Tape<float>& t, nn::Var err, float d) {
  nn::Var a = t.clamp(err, -d, d);
  return t.mul(a, t.sub(err, t.scale(a, 0.5f)));
}

}  // namespace

// One env block of the update (update_blocks > 1): its tape, gradient buffer, scratch and the
// sums of its rows' statistics.
struct PpoCritic::Block {
  explicit Block(const nn::ParamStore<float>& store) : grads(store) {}
  nn::Tape<float> tape;
  nn::GradBuffer<float> grads;
  nn::Buffer<float> norm, in, ret, val, targets;
  enum Sum { kLoss, kClipped };
  std::array<double, 2> sums{};  // over the block's rows, by Sum
};

nn::NetworkBytes PpoCritic::bytes_for(const PpoConfig& c, const TaskShape& s) {
  nn::ParamCount<float> n;
  const int in = critic_input_dim(c, s);
  if (c.feature_norm) nn::LayerNorm<float>::count(n, in);
  nn::Mlp<float>::count(n, critic_mlp(c, in));
  // Values, gradients, Adam's m and v (and a gradient buffer per update block); the state holds
  // the values and the moments.
  return {n.bytes(4 + (c.update_blocks > 1 ? c.update_blocks : 0)), n.saved_bytes(3)};
}

int64_t PpoCritic::allocated_bytes() const {
  return store_.allocated_bytes() + opt_.allocated_bytes() + blocks_.grad_bytes();
}

PpoCritic::PpoCritic(const PpoConfig& config, const TaskShape& shape, uint64_t seed)
    : config_(config),
      shape_(shape),
      in_dim_(critic_input_dim(config, shape)),
      in_ln_(config.feature_norm ? std::optional<nn::LayerNorm<float>>(std::in_place, store_,
                                                                       "critic.in_ln", in_dim_)
                                 : std::nullopt),
      net_(store_, "critic", critic_mlp(config, in_dim_),
           rng::StreamKey::make(seed, rng::stream_id("ppo.critic.init"), 0, 0)),
      opt_(store_, adam(config.lr_critic, config.adam_eps)),
      norm_(1, rl::RunningNormOptions::value_norm()),
      in_norm_(in_dim_, rl::RunningNormOptions::obs_norm()),
      in_pending_(in_dim_, rl::RunningNormOptions::obs_norm()) {
  blocks_.make(config_.update_blocks, store_, [this](int k) { compute_block(k); });
}

PpoCritic::~PpoCritic() = default;

void PpoCritic::set_ranks(int rank, int size, Collective::Channel* channel) {
  blocks_.set_ranks(rank, size, channel);
}

void PpoCritic::values_rows(int begin, int end, const float* input, float* values,
                            nn::Workspace<float>& ws) const {
  if (end <= begin) return;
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
  nn::CMatMap<float> v = net_.infer(x, ws);
  for (int k = 0; k < end - begin; ++k) values[begin + k] = v(k, 0);
}

PpoCritic::RowTerms PpoCritic::row_terms(nn::Tape<float>& t, const float* input, int rows,
                                         const float* returns, const float* old_values,
                                         float* targets, float* norm_scratch) const {
  if (config_.use_value_norm)
    norm_.normalize(returns, targets, rows);
  else
    std::copy(returns, returns + rows, targets);
  const auto d = static_cast<float>(config_.huber_delta);
  const float* xin = normalized(input, rows, norm_scratch);
  nn::Var x = t.view(xin, rows, in_dim_);  // the minibatch buffers outlive the backward pass
  if (in_ln_) x = in_ln_->forward(t, x);
  nn::Var v = net_.forward(t, x);
  nn::Var target = t.view(targets, rows, 1);
  RowTerms r;
  r.loss = huber_elementwise(t, t.sub(target, v), d);
  r.unclipped = r.loss;
  if (config_.use_value_clip) {
    const auto c = static_cast<float>(config_.value_clip);
    nn::Var old = t.view(old_values, rows, 1);
    nn::Var vc = t.add(old, t.clamp(t.sub(v, old), -c, c));
    r.clipped = huber_elementwise(t, t.sub(target, vc), d);
    r.loss = t.maximum(r.loss, r.clipped);
  }
  return r;
}

double PpoCritic::clipped_rows(const nn::Tape<float>& t, const RowTerms& terms, int rows) const {
  if (!config_.use_value_clip) return 0.0;
  // Rows where the clipped loss is strictly the larger one (the value left the clip range on
  // the wrong side, so its gradient is cut).
  auto hu = t.value(terms.unclipped);
  auto hc = t.value(terms.clipped);
  double n = 0.0;
  for (int r = 0; r < rows; ++r) n += hc(r, 0) > hu(r, 0) ? 1.0 : 0.0;
  return n;
}

CriticStats PpoCritic::compute_gradients(const float* input, int rows, const float* returns,
                                         const float* old_values) {
  store_.zero_grad();
  tape_.reset();
  nn::Tape<float>& t = tape_;
  const RowTerms terms =
      row_terms(t, input, rows, returns, old_values, mb_targets_.ensure(static_cast<size_t>(rows)),
                mb_norm_.ensure(static_cast<size_t>(rows) * in_dim_));
  nn::Var loss = t.scale(t.mean(terms.loss), static_cast<float>(config_.value_coef));
  t.backward(loss);
  CriticStats st;
  st.value_loss = t.scalar(loss);
  if (config_.use_value_clip) st.clip_fraction = rows ? clipped_rows(t, terms, rows) / rows : 0.0;
  st.minibatches = 1;
  return st;
}

double PpoCritic::apply_gradients() {
  const double norm = nn::grad_norm(store_);
  const double coef =
      config_.max_grad_norm > 0 ? nn::clip_coefficient(norm, config_.max_grad_norm) : 1.0;
  opt_.step(static_cast<float>(coef));
  return norm;
}

// The loss of compute_gradients on block k's rows of the current minibatch, each row's term
// over the whole minibatch's `minibatch_rows`, into the block's own gradient buffer.
void PpoCritic::compute_block(int k) {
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
  float* ret = b.ret.ensure(n);
  float* val = b.val.ensure(n);
  float* targets = b.targets.ensure(n);
  rl::gather_rows(buffer.critic_input(0), in_dim_, idx, in);
  rl::gather_rows(buffer.returns(), 1, idx, ret);
  rl::gather_rows(buffer.values(0), 1, idx, val);
  nn::Tape<float>& t = b.tape;
  t.reset();
  const RowTerms terms = row_terms(t, in, rows, ret, val, targets, b.norm.ensure(n * in_dim_));
  nn::Var sum = t.sum(terms.loss);
  const auto scale = static_cast<float>(config_.value_coef / static_cast<double>(minibatch_rows));
  t.backward(t.scale(sum, scale), 1.0f, &b.grads);
  b.sums[Block::kLoss] = config_.value_coef * static_cast<double>(t.scalar(sum));
  b.sums[Block::kClipped] = clipped_rows(t, terms, rows);
}

CriticStats PpoCritic::train(rl::RolloutBuffer& buffer, uint64_t seed, uint64_t update,
                             const BlockRunner& run) {
  const int64_t samples = buffer.samples();
  CriticStats total;
  if (samples == 0) return total;
  // MAPPO's order: the rollout's returns join ValueNorm, then the targets are normalised with
  // the updated statistics. The rollout's values (for value clipping) stay in the scale they
  // were predicted in, as in MAPPO's implementation.
  if (config_.use_value_norm) norm_.update(buffer.returns(), samples);
  if (!sampler_ || sampler_->samples() != samples ||
      sampler_->minibatch_count() != config_.minibatches)
    sampler_.emplace(samples, config_.minibatches);
  if (config_.update_blocks > 1)
    train_in_blocks(buffer, seed, update, run, total);
  else
    train_one_tape(buffer, seed, update, total);
  if (total.minibatches > 0) {
    const double k = static_cast<double>(total.minibatches);
    total.value_loss /= k;
    total.grad_norm /= k;
    total.clip_fraction /= k;
  }
  return total;
}

void PpoCritic::train_in_blocks(rl::RolloutBuffer& buffer, uint64_t seed, uint64_t update,
                                const BlockRunner& run, CriticStats& total) {
  for (int epoch = 0; epoch < config_.epochs; ++epoch) {
    sampler_->shuffle(seed, update, static_cast<uint64_t>(epoch));
    for (int m = 0; m < sampler_->minibatch_count(); ++m) {
      std::span<const int32_t> idx = sampler_->minibatch(m);
      blocks_.run_minibatch(idx, buffer, sampler_->max_minibatch_size(), run);
      store_.reduce_grads(blocks_.grads());
      const auto rows = static_cast<int64_t>(idx.size());
      double loss = 0.0, clipped = 0.0;
      for (const auto& b : blocks_.blocks()) {  // in block order
        loss += b->sums[Block::kLoss];
        clipped += b->sums[Block::kClipped];
      }
      const double n = static_cast<double>(rows);
      total.value_loss += loss / n;
      total.clip_fraction += config_.use_value_clip ? clipped / n : 0.0;
      total.grad_norm += apply_gradients();
      total.minibatches += 1;
    }
  }
}

void PpoCritic::train_one_tape(rl::RolloutBuffer& buffer, uint64_t seed, uint64_t update,
                               CriticStats& total) {
  const size_t max_rows = static_cast<size_t>(sampler_->max_minibatch_size());
  float* in = mb_input_.ensure(max_rows * in_dim_);
  float* ret = mb_returns_.ensure(max_rows);
  float* val = mb_values_.ensure(max_rows);
  for (int epoch = 0; epoch < config_.epochs; ++epoch) {
    sampler_->shuffle(seed, update, static_cast<uint64_t>(epoch));
    for (int m = 0; m < sampler_->minibatch_count(); ++m) {
      std::span<const int32_t> idx = sampler_->minibatch(m);
      rl::gather_rows(buffer.critic_input(0), in_dim_, idx, in);
      rl::gather_rows(buffer.returns(), 1, idx, ret);
      rl::gather_rows(buffer.values(0), 1, idx, val);
      CriticStats st = compute_gradients(in, static_cast<int>(idx.size()), ret, val);
      st.grad_norm = apply_gradients();
      total.value_loss += st.value_loss;
      total.grad_norm += st.grad_norm;
      total.clip_fraction += st.clip_fraction;
      total.minibatches += 1;
    }
  }
}

void PpoCritic::save_state(StateDict& dict, std::string_view prefix) const {
  const std::string p(prefix);
  store_.save(dict, p + "params/");
  opt_.save(dict, p + "opt/");
  save_norm(norm_, dict, p + "value_norm/");
  save_norm(in_norm_, dict, p + "input_norm/");
}

Status PpoCritic::load_state(const StateDict& dict, std::string_view prefix) {
  const std::string p(prefix);
  Status s = load_norm(norm_, dict, p + "value_norm/");
  if (!s.ok()) return s;
  s = load_norm(in_norm_, dict, p + "input_norm/");
  if (!s.ok()) return s;
  s = store_.load(dict, p + "params/");
  if (!s.ok()) return s;
  return opt_.load(dict, p + "opt/");
}

const float* PpoCritic::normalized(const float* input, int64_t rows, float* scratch) const {
  if (!config_.normalize_inputs) return input;
  in_norm_.normalize(input, scratch, rows);
  return scratch;
}

void PpoCritic::observe_inputs(const float* input, int64_t rows) {
  if (config_.normalize_inputs) in_pending_.update(input, rows);
}

void PpoCritic::commit_input_stats() {
  if (!config_.normalize_inputs) return;
  in_norm_.merge(in_pending_);
  in_pending_.reset();
}

}  // namespace mf::ppo
