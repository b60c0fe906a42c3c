#include "operators/rl/rollout_buffer.h"

#include <algorithm>
#include <cstring>
#include <limits>

#include "operators/rl/advantage_norm.h"
#include "operators/rl/gae.h"
#include "operators/rl/minibatch.h"
#include "operators/rl/running_norm.h"

namespace mf::rl {

std::string RolloutConfig::check() const {
  if (steps <= 0) return "rollout: steps must be positive";
  if (envs <= 0) return "rollout: envs must be positive";
  if (agents <= 0) return "rollout: agents must be positive";
  if (obs_dim <= 0) return "rollout: obs_dim must be positive";
  if (state_dim < 0 || critic_dim < 0 || actor_hidden_dim < 0 || critic_hidden_dim < 0) {
    return "rollout: optional dimensions must be >= 0";
  }
  const int64_t samples = static_cast<int64_t>(steps) * envs * agents;
  if (samples > std::numeric_limits<int32_t>::max())
    return "rollout: steps*envs*agents must fit in int32";
  return {};
}

RolloutMinibatch::RolloutMinibatch(const RolloutConfig& c, int64_t max_rows)
    : obs(max_rows, c.obs_dim),
      state(max_rows, c.state_dim),
      critic_input(max_rows, c.critic_dim),
      actor_hidden(max_rows, c.actor_hidden_dim),
      critic_hidden(max_rows, c.critic_hidden_dim),
      actions(static_cast<size_t>(max_rows)),
      log_probs(max_rows),
      values(max_rows),
      advantages(max_rows),
      returns(max_rows) {}

RolloutBuffer::RolloutBuffer(const RolloutConfig& c)
    : config_(c),
      rows_(static_cast<size_t>(c.rows())),
      obs_stride_(rows_ * c.obs_dim),
      state_stride_(static_cast<size_t>(c.envs) * c.state_dim),
      critic_stride_(rows_ * c.critic_dim),
      actor_h_stride_(rows_ * c.actor_hidden_dim),
      critic_h_stride_(rows_ * c.critic_hidden_dim) {
  const size_t T = static_cast<size_t>(c.steps);
  obs_.assign(T * obs_stride_, 0.0f);
  state_.assign(T * state_stride_, 0.0f);
  critic_.assign(T * critic_stride_, 0.0f);
  actor_h_.assign(T * actor_h_stride_, 0.0f);
  critic_h_.assign(T * critic_h_stride_, 0.0f);
  actions_.assign(T * rows_, 0);
  log_probs_.assign(T * rows_, 0.0f);
  values_.assign(T * rows_, 0.0f);
  rewards_.assign(T * rows_, 0.0f);
  trunc_values_.assign(T * rows_, 0.0f);
  last_values_.assign(rows_, 0.0f);
  terminated_.assign(T * c.envs, 0);
  truncated_.assign(T * c.envs, 0);
  advantages_.assign(T * rows_, 0.0f);
  returns_.assign(T * rows_, 0.0f);
  dn_values_.assign(T * rows_, 0.0f);
  dn_trunc_.assign(T * rows_, 0.0f);
  dn_last_.assign(rows_, 0.0f);
}

// Widths are floats (ints, flags) per agent row or env row of one step.
template <class Self, class F>
void RolloutBuffer::for_each_input(Self& b, F&& f) {
  const RolloutConfig& c = b.config_;
  f(b.obs_, c.obs_dim, true);
  f(b.state_, c.state_dim, false);
  f(b.critic_, c.critic_dim, true);
  f(b.actor_h_, c.actor_hidden_dim, true);
  f(b.critic_h_, c.critic_hidden_dim, true);
  f(b.actions_, 1, true);
  f(b.log_probs_, 1, true);
  f(b.values_, 1, true);
  f(b.rewards_, 1, true);
  f(b.trunc_values_, 1, true);
  f(b.terminated_, 1, false);
  f(b.truncated_, 1, false);
}

size_t RolloutBuffer::packed_bytes(int steps, int envs) const {
  size_t bytes = 0;
  const size_t e = static_cast<size_t>(envs), n = static_cast<size_t>(config_.agents);
  for_each_input(*this, [&](const auto& v, int width, bool per_agent) {
    bytes += static_cast<size_t>(steps) * (per_agent ? e * n : e) * static_cast<size_t>(width) *
             sizeof(v[0]);
  });
  return bytes + e * n * sizeof(float);  // last_values
}

void RolloutBuffer::pack(std::byte* out) const {
  const size_t T = static_cast<size_t>(count_);
  const size_t e = static_cast<size_t>(config_.envs);
  // Steps 0 .. T-1 of a field are contiguous, as are the rows of one step.
  for_each_input(*this, [&](const auto& v, int width, bool per_agent) {
    const size_t n = T * (per_agent ? rows_ : e) * static_cast<size_t>(width) * sizeof(v[0]);
    if (n > 0) std::memcpy(out, v.data(), n);
    out += n;
  });
  std::memcpy(out, last_values_.data(), rows_ * sizeof(float));
}

void RolloutBuffer::unpack_block(const std::byte* in, int first_env, int envs, int steps) {
  const size_t N = static_cast<size_t>(config_.agents);
  const size_t src_e = static_cast<size_t>(envs), dst_e = static_cast<size_t>(config_.envs);
  const size_t e0 = static_cast<size_t>(first_env);
  for_each_input(*this, [&](auto& v, int width, bool per_agent) {
    const size_t w = static_cast<size_t>(width) * (per_agent ? N : 1);
    const size_t src = src_e * w * sizeof(v[0]);
    for (int t = 0; t < steps && src > 0; ++t) {
      std::memcpy(v.data() + static_cast<size_t>(t) * dst_e * w + e0 * w, in, src);
      in += src;
    }
  });
  std::memcpy(last_values_.data() + e0 * N, in, src_e * N * sizeof(float));
  count_ = steps;
}

size_t RolloutBuffer::packed_result_bytes() const {
  return 2 * static_cast<size_t>(count_) * rows_ * sizeof(float);
}

void RolloutBuffer::pack_results(std::byte* out) const {
  const size_t n = static_cast<size_t>(count_) * rows_ * sizeof(float);
  std::memcpy(out, advantages_.data(), n);
  std::memcpy(out + n, returns_.data(), n);
}

void RolloutBuffer::unpack_results_block(const std::byte* in, int first_env, int envs, int steps) {
  const size_t N = static_cast<size_t>(config_.agents);
  const size_t src = static_cast<size_t>(envs) * N, dst = rows_;
  const size_t at = static_cast<size_t>(first_env) * N;
  for (std::vector<float>* v : {&advantages_, &returns_})
    for (int t = 0; t < steps; ++t) {
      std::memcpy(v->data() + static_cast<size_t>(t) * dst + at, in, src * sizeof(float));
      in += src * sizeof(float);
    }
  count_ = steps;
}

int64_t RolloutBuffer::bytes_for(const RolloutConfig& c) {
  // As the constructor, in 4-byte words (floats and int32) and bytes (the two flag arrays):
  // per step and row the five wide inputs and nine scalars, per step and env the state and the
  // two flags, per row the last value and its denormalised copy.
  const int64_t T = c.steps, rows = static_cast<int64_t>(c.envs) * c.agents;
  const int64_t per_row_step =
      static_cast<int64_t>(c.obs_dim) + c.critic_dim + c.actor_hidden_dim + c.critic_hidden_dim + 9;
  int64_t words = 0, bytes = 0;
  if (__builtin_mul_overflow(T * rows, per_row_step, &words) ||
      __builtin_add_overflow(words, T * c.envs * c.state_dim + 2 * rows, &words) ||
      __builtin_mul_overflow(words, 4, &bytes) ||
      __builtin_add_overflow(bytes, 2 * T * c.envs, &bytes))
    return std::numeric_limits<int64_t>::max();
  return bytes;
}

int64_t RolloutBuffer::bytes() const {
  int64_t b = 0;
  for (const std::vector<float>* v :
       {&obs_, &state_, &critic_, &actor_h_, &critic_h_, &log_probs_, &values_, &rewards_,
        &trunc_values_, &last_values_, &advantages_, &returns_, &dn_values_, &dn_trunc_, &dn_last_})
    b += static_cast<int64_t>(v->size() * sizeof(float));
  b += static_cast<int64_t>(actions_.size() * sizeof(int32_t));
  b += static_cast<int64_t>((terminated_.size() + truncated_.size()) * sizeof(uint8_t));
  return b;
}

namespace {
template <class T>
void copy_n(const T* src, size_t n, T* dst) {
  if (n != 0 && src != nullptr) std::memcpy(dst, src, n * sizeof(T));
}
}  // namespace

bool RolloutBuffer::store(const RolloutStep& s) {
  if (full()) return false;
  const int t = count_;
  const size_t E = static_cast<size_t>(config_.envs);
  copy_n(s.obs, obs_stride_, obs(t));
  copy_n(s.state, state_stride_, state(t));
  copy_n(s.critic_input, critic_stride_, critic_input(t));
  copy_n(s.actor_hidden, actor_h_stride_, actor_hidden(t));
  copy_n(s.critic_hidden, critic_h_stride_, critic_hidden(t));
  copy_n(s.actions, rows_, actions(t));
  copy_n(s.log_probs, rows_, log_probs(t));
  copy_n(s.values, rows_, values(t));
  copy_n(s.rewards, rows_, rewards(t));
  copy_n(s.terminated, E, terminated(t));
  copy_n(s.truncated, E, truncated(t));
  if (s.truncation_values != nullptr) {
    copy_n(s.truncation_values, rows_, truncation_values(t));
  } else {
    std::fill_n(truncation_values(t), rows_, 0.0f);
  }
  ++count_;
  return true;
}

ConstMatrixMapF RolloutBuffer::advantages_matrix() const {
  return ConstMatrixMapF(advantages_.data(), count_, static_cast<Eigen::Index>(rows_));
}

ConstMatrixMapF RolloutBuffer::returns_matrix() const {
  return ConstMatrixMapF(returns_.data(), count_, static_cast<Eigen::Index>(rows_));
}

const float* RolloutBuffer::values_in_return_scale(const RunningNorm* value_norm,
                                                   const float** trunc, const float** last) {
  if (value_norm == nullptr) {
    *trunc = trunc_values_.data();
    *last = last_values_.data();
    return values_.data();
  }
  const int64_t n = static_cast<int64_t>(count_) * static_cast<int64_t>(rows_);
  value_norm->denormalize(values_.data(), dn_values_.data(), n);
  value_norm->denormalize(trunc_values_.data(), dn_trunc_.data(), n);
  value_norm->denormalize(last_values_.data(), dn_last_.data(), static_cast<int64_t>(rows_));
  *trunc = dn_trunc_.data();
  *last = dn_last_.data();
  return dn_values_.data();
}

void RolloutBuffer::compute_advantages(float gamma, float lambda, const RunningNorm* value_norm) {
  if (count_ == 0) return;
  GaeInput in;
  in.steps = count_;
  in.rows = static_cast<int>(rows_);
  in.rows_per_flag = config_.agents;
  in.rewards = rewards_.data();
  in.values = values_in_return_scale(value_norm, &in.truncation_values, &in.last_values);
  in.terminated = terminated_.data();
  in.truncated = truncated_.data();
  compute_gae(in, gamma, lambda, advantages_.data(), returns_.data());
}

void RolloutBuffer::compute_returns(float gamma, const RunningNorm* value_norm) {
  if (count_ == 0) return;
  GaeInput in;
  in.steps = count_;
  in.rows = static_cast<int>(rows_);
  in.rows_per_flag = config_.agents;
  in.rewards = rewards_.data();
  in.values = values_in_return_scale(value_norm, &in.truncation_values, &in.last_values);
  in.terminated = terminated_.data();
  in.truncated = truncated_.data();
  compute_discounted_returns(in, gamma, returns_.data());
  const size_t n = static_cast<size_t>(count_) * rows_;
  for (size_t i = 0; i < n; ++i) advantages_[i] = returns_[i] - in.values[i];
}

void RolloutBuffer::normalize_advantages(bool per_agent, float epsilon) {
  const int64_t n = samples();
  if (per_agent) {
    normalize_advantages_per_agent(advantages_.data(), n, config_.agents, epsilon);
  } else {
    mf::rl::normalize_advantages(advantages_.data(), n, epsilon);
  }
}

void RolloutBuffer::gather(std::span<const int32_t> idx, RolloutMinibatch& mb) const {
  const size_t R = rows_;
  const size_t N = static_cast<size_t>(config_.agents);
  const size_t E = static_cast<size_t>(config_.envs);
  const size_t od = static_cast<size_t>(config_.obs_dim);
  const size_t sd = static_cast<size_t>(config_.state_dim);
  const size_t cd = static_cast<size_t>(config_.critic_dim);
  const size_t ah = static_cast<size_t>(config_.actor_hidden_dim);
  const size_t ch = static_cast<size_t>(config_.critic_hidden_dim);
  for (size_t k = 0; k < idx.size(); ++k) {
    const size_t s = static_cast<size_t>(idx[k]);
    const size_t t = s / R;
    const size_t env_row = t * E + (s % R) / N;  // state row of the sample's env
    std::memcpy(mb.obs.data() + k * od, obs_.data() + s * od, od * sizeof(float));
    if (sd != 0) {
      std::memcpy(mb.state.data() + k * sd, state_.data() + env_row * sd, sd * sizeof(float));
    }
    if (cd != 0) {
      std::memcpy(mb.critic_input.data() + k * cd, critic_.data() + s * cd, cd * sizeof(float));
    }
    if (ah != 0) {
      std::memcpy(mb.actor_hidden.data() + k * ah, actor_h_.data() + s * ah, ah * sizeof(float));
    }
    if (ch != 0) {
      std::memcpy(mb.critic_hidden.data() + k * ch, critic_h_.data() + s * ch, ch * sizeof(float));
    }
    mb.actions[k] = actions_[s];
    mb.log_probs[static_cast<Eigen::Index>(k)] = log_probs_[s];
    mb.values[static_cast<Eigen::Index>(k)] = values_[s];
    mb.advantages[static_cast<Eigen::Index>(k)] = advantages_[s];
    mb.returns[static_cast<Eigen::Index>(k)] = returns_[s];
  }
  mb.rows = static_cast<int64_t>(idx.size());
}

void RolloutBuffer::gather_env_states(std::span<const int32_t> idx, float* dst) const {
  gather_rows(state_.data(), config_.state_dim, idx, dst);
}

}  // namespace mf::rl
