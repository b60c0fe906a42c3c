#include "operators/rl/replay_buffer.h"

#include <cstring>

#include "base/counter_rng.h"

namespace mf::rl {

std::string ReplayConfig::check() const {
  if (capacity <= 0) return "replay: capacity must be positive";
  if (agents <= 0) return "replay: agents must be positive";
  if (obs_dim <= 0) return "replay: obs_dim must be positive";
  if (state_dim < 0) return "replay: state_dim must be >= 0";
  return {};
}

ReplayBatch::ReplayBatch(const ReplayConfig& c, int max_batch)
    : obs(static_cast<Eigen::Index>(max_batch) * c.agents, c.obs_dim),
      next_obs(static_cast<Eigen::Index>(max_batch) * c.agents, c.obs_dim),
      state(max_batch, c.state_dim),
      next_state(max_batch, c.state_dim),
      actions(static_cast<size_t>(max_batch) * c.agents),
      rewards(static_cast<Eigen::Index>(max_batch) * c.agents),
      terminated(max_batch),
      slots(static_cast<size_t>(max_batch)) {}

ReplayBuffer::ReplayBuffer(const ReplayConfig& c)
    : config_(c),
      obs_stride_(static_cast<int64_t>(c.agents) * c.obs_dim),
      state_stride_(c.state_dim) {
  const size_t cap = static_cast<size_t>(c.capacity);
  obs_.assign(cap * obs_stride_, 0.0f);
  next_obs_.assign(cap * obs_stride_, 0.0f);
  state_.assign(cap * state_stride_, 0.0f);
  next_state_.assign(cap * state_stride_, 0.0f);
  rewards_.assign(cap * c.agents, 0.0f);
  actions_.assign(cap * c.agents, 0);
  terminated_.assign(cap, 0);
}

void ReplayBuffer::clear() {
  size_ = 0;
  head_ = 0;
  pushed_ = 0;
}

void ReplayBuffer::push(int envs, const float* obs, const float* state, const int32_t* actions,
                        const float* rewards, const float* next_obs, const float* next_state,
                        const uint8_t* terminated) {
  const size_t os = static_cast<size_t>(obs_stride_);
  const size_t ss = static_cast<size_t>(state_stride_);
  const size_t N = static_cast<size_t>(config_.agents);
  for (int e = 0; e < envs; ++e) {
    const size_t h = static_cast<size_t>(head_);
    const size_t ue = static_cast<size_t>(e);
    std::memcpy(obs_.data() + h * os, obs + ue * os, os * sizeof(float));
    std::memcpy(next_obs_.data() + h * os, next_obs + ue * os, os * sizeof(float));
    if (ss != 0) {
      std::memcpy(state_.data() + h * ss, state + ue * ss, ss * sizeof(float));
      std::memcpy(next_state_.data() + h * ss, next_state + ue * ss, ss * sizeof(float));
    }
    std::memcpy(actions_.data() + h * N, actions + ue * N, N * sizeof(int32_t));
    std::memcpy(rewards_.data() + h * N, rewards + ue * N, N * sizeof(float));
    terminated_[h] = terminated[e] != 0 ? 1 : 0;
    head_ = (head_ + 1) % config_.capacity;
    if (size_ < config_.capacity) ++size_;
    ++pushed_;
  }
}

void ReplayBuffer::sample(uint64_t seed, uint64_t update, int batch, ReplayBatch& out) const {
  static constexpr uint64_t kStream = rng::stream_id("rl.replay");
  const rng::StreamKey key = rng::StreamKey::make(seed, kStream, update, 0);
  const uint32_t n = static_cast<uint32_t>(size_);
  if (n == 0) {
    out.rows = 0;
    return;
  }
  if (batch > static_cast<int>(out.slots.size())) batch = static_cast<int>(out.slots.size());
  for (int b = 0; b < batch; ++b) {
    out.slots[static_cast<size_t>(b)] =
        static_cast<int32_t>(key.below(n, 0, 0, static_cast<uint64_t>(b)));
  }
  gather(out.slots.data(), batch, out);
}

void ReplayBuffer::gather(const int32_t* slots, int batch, ReplayBatch& out) const {
  const size_t os = static_cast<size_t>(obs_stride_);
  const size_t ss = static_cast<size_t>(state_stride_);
  const size_t N = static_cast<size_t>(config_.agents);
  for (int b = 0; b < batch; ++b) {
    const size_t s = static_cast<size_t>(slots[b]);
    const size_t ub = static_cast<size_t>(b);
    if (slots != out.slots.data()) out.slots[ub] = slots[b];
    std::memcpy(out.obs.data() + ub * os, obs_.data() + s * os, os * sizeof(float));
    std::memcpy(out.next_obs.data() + ub * os, next_obs_.data() + s * os, os * sizeof(float));
    if (ss != 0) {
      std::memcpy(out.state.data() + ub * ss, state_.data() + s * ss, ss * sizeof(float));
      std::memcpy(out.next_state.data() + ub * ss, next_state_.data() + s * ss, ss * sizeof(float));
    }
    std::memcpy(out.actions.data() + ub * N, actions_.data() + s * N, N * sizeof(int32_t));
    std::memcpy(out.rewards.data() + ub * N, rewards_.data() + s * N, N * sizeof(float));
    out.terminated[static_cast<Eigen::Index>(b)] = terminated_[s] != 0 ? 1.0f : 0.0f;
  }
  out.rows = batch;
}

}  // namespace mf::rl
