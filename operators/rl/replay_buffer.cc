#include "operators/rl/replay_buffer.h"

#include <algorithm>
#include <cstddef>
#include <cstring>
#include <limits>
#include <utility>

namespace mf::rl {

std::string ReplayConfig::check() const {
  if (episode_length <= 0) return "episode_length must be positive";
  if (envs <= 0) return "envs must be positive";
  if (agents <= 0) return "agents must be positive";
  if (obs_dim <= 0) return "obs_dim must be positive";
  if (capacity <= 0) return "capacity must be positive";
  return "";
}

std::string ReplayConfig::check_writable() const {
  if (capacity < envs)
    return "capacity (" + std::to_string(capacity) + " episodes) must hold at least the " +
           std::to_string(envs) + " episodes written together (one per env)";
  return "";
}

TransitionBatch::TransitionBatch(const ReplayConfig& c, int max_batch)
    : obs(static_cast<Eigen::Index>(max_batch) * c.agents, c.obs_dim),
      next_obs(static_cast<Eigen::Index>(max_batch) * c.agents, c.obs_dim),
      actions(static_cast<size_t>(max_batch) * c.agents, 0),
      rewards(static_cast<Eigen::Index>(max_batch) * c.agents),
      terminated(max_batch),
      drawn(static_cast<size_t>(max_batch), 0) {}

EpisodeBatch::EpisodeBatch(const ReplayConfig& c, int max_batch)
    : obs(static_cast<Eigen::Index>(c.episode_length + 1) * max_batch * c.agents, c.obs_dim),
      actions(static_cast<size_t>(c.episode_length) * max_batch * c.agents, 0),
      rewards(static_cast<Eigen::Index>(c.episode_length) * max_batch * c.agents),
      terminated(static_cast<Eigen::Index>(c.episode_length) * max_batch),
      drawn(static_cast<size_t>(max_batch), 0) {}

ReplayBuffer::ReplayBuffer(const ReplayConfig& config) : config_(config) {}

void ReplayBuffer::allocate() {
  const size_t slots = static_cast<size_t>(config_.capacity);
  const size_t steps = slots * static_cast<size_t>(config_.episode_length);
  obs_.assign(slots * static_cast<size_t>(config_.floats_per_slot()), 0.0f);
  actions_.assign(steps * static_cast<size_t>(config_.agents), 0);
  rewards_.assign(steps * static_cast<size_t>(config_.agents), 0.0f);
  terminated_.assign(steps, 0);
}

int64_t ReplayBuffer::bytes_for(const ReplayConfig& c) {
  // As allocate(): per slot its T+1 observation rows, per step and agent an action and a reward,
  // per step a termination flag (4 bytes each).
  const int64_t steps = static_cast<int64_t>(c.capacity) * c.episode_length;
  int64_t words = 0, bytes = 0;
  if (__builtin_mul_overflow(static_cast<int64_t>(c.capacity), c.floats_per_slot(), &words) ||
      __builtin_add_overflow(words, steps * (2 * static_cast<int64_t>(c.agents) + 1), &words) ||
      __builtin_mul_overflow(words, 4, &bytes))
    return std::numeric_limits<int64_t>::max();
  return bytes;
}

int64_t ReplayBuffer::bytes() const {
  return static_cast<int64_t>((obs_.size() + rewards_.size()) * sizeof(float) +
                              (actions_.size() + terminated_.size()) * sizeof(int32_t));
}

void ReplayBuffer::clear() {
  size_ = head_ = pushed_ = 0;
  writing_ = false;
  steps_written_ = 0;
  final_written_ = false;
}

Status ReplayBuffer::begin_episodes() {
  if (writing_) return Status::error("replay: begin_episodes while the previous episodes are open");
  if (std::string e = config_.check_writable(); !e.empty()) return Status::error("replay: " + e);
  if (!allocated()) allocate();
  // The E slots about to be overwritten leave the sampleable set now.
  size_ = std::min<int64_t>(size_, config_.capacity - config_.envs);
  writing_ = true;
  steps_written_ = 0;
  final_written_ = false;
  return Status();
}

Status ReplayBuffer::write_step(int t, const float* obs, const int32_t* actions,
                                const float* rewards, const int32_t* terminated) {
  if (!writing_) return Status::error("replay: write_step without begin_episodes");
  if (t != steps_written_ || t >= config_.episode_length)
    return Status::error("replay: step " + std::to_string(t) + " written, expected step " +
                         std::to_string(steps_written_) + " of " +
                         std::to_string(config_.episode_length));
  const int N = config_.agents, d = config_.obs_dim, T = config_.episode_length;
  for (int e = 0; e < config_.envs; ++e) {
    const int64_t slot = (head_ + e) % config_.capacity;
    std::memcpy(obs_.data() + slot * config_.floats_per_slot() + static_cast<int64_t>(t) * N * d,
                obs + static_cast<int64_t>(e) * N * d, sizeof(float) * N * d);
    const int64_t step = slot * T + t;
    std::memcpy(actions_.data() + step * N, actions + static_cast<int64_t>(e) * N,
                sizeof(int32_t) * N);
    std::memcpy(rewards_.data() + step * N, rewards + static_cast<int64_t>(e) * N,
                sizeof(float) * N);
    terminated_[static_cast<size_t>(step)] = terminated[e] != 0 ? 1 : 0;
  }
  ++steps_written_;
  return Status();
}

Status ReplayBuffer::write_final(const float* obs) {
  if (!writing_) return Status::error("replay: write_final without begin_episodes");
  const int N = config_.agents, d = config_.obs_dim, T = config_.episode_length;
  for (int e = 0; e < config_.envs; ++e) {
    const int64_t slot = (head_ + e) % config_.capacity;
    std::memcpy(obs_.data() + slot * config_.floats_per_slot() + static_cast<int64_t>(T) * N * d,
                obs + static_cast<int64_t>(e) * N * d, sizeof(float) * N * d);
  }
  final_written_ = true;
  return Status();
}

Status ReplayBuffer::commit() {
  if (!writing_) return Status::error("replay: commit without begin_episodes");
  if (steps_written_ != config_.episode_length || !final_written_)
    return Status::error("replay: commit after " + std::to_string(steps_written_) + " of " +
                         std::to_string(config_.episode_length) + " steps" +
                         (final_written_ ? "" : " and without the final observation"));
  head_ = (head_ + config_.envs) % config_.capacity;
  size_ += config_.envs;
  pushed_ += config_.envs;
  writing_ = false;
  return Status();
}

int64_t ReplayBuffer::slot_of(int64_t k) const {
  return ((head_ - size_ + k) % config_.capacity + config_.capacity) % config_.capacity;
}

const float* ReplayBuffer::obs(int64_t slot, int t) const {
  return obs_.data() + slot * config_.floats_per_slot() +
         static_cast<int64_t>(t) * config_.agents * config_.obs_dim;
}
const int32_t* ReplayBuffer::actions(int64_t slot, int t) const {
  return actions_.data() + (slot * config_.episode_length + t) * config_.agents;
}
const float* ReplayBuffer::rewards(int64_t slot, int t) const {
  return rewards_.data() + (slot * config_.episode_length + t) * config_.agents;
}

void ReplayBuffer::sample_transitions(rng::StreamKey key, int batch, TransitionBatch& out) const {
  const int B = std::min<int>(batch, static_cast<int>(out.drawn.size()));
  out.rows = transitions() == 0 ? 0 : B;
  const int N = config_.agents, d = config_.obs_dim, T = config_.episode_length;
  const size_t nd = sizeof(float) * N * d;
  for (int b = 0; b < out.rows; ++b) {
    const auto j = static_cast<int64_t>(key.uniform(static_cast<uint64_t>(b), 0, 0) *
                                        static_cast<double>(transitions()));
    const int64_t k = j / T;
    const int t = static_cast<int>(j % T);
    const int64_t slot = slot_of(k);
    out.drawn[static_cast<size_t>(b)] = j;
    std::memcpy(out.obs.data() + static_cast<int64_t>(b) * N * d, obs(slot, t), nd);
    std::memcpy(out.next_obs.data() + static_cast<int64_t>(b) * N * d, obs(slot, t + 1), nd);
    std::memcpy(out.actions.data() + static_cast<int64_t>(b) * N, actions(slot, t),
                sizeof(int32_t) * N);
    std::memcpy(out.rewards.data() + static_cast<int64_t>(b) * N, rewards(slot, t),
                sizeof(float) * N);
    out.terminated[b] = terminated_[static_cast<size_t>(slot * T + t)] != 0 ? 1.0f : 0.0f;
  }
}

void ReplayBuffer::sample_episodes(rng::StreamKey key, int batch, EpisodeBatch& out) const {
  const int B = std::min<int>(batch, static_cast<int>(out.drawn.size()));
  out.rows = size_ == 0 ? 0 : B;
  const int N = config_.agents, d = config_.obs_dim, T = config_.episode_length;
  const size_t nd = sizeof(float) * N * d;
  for (int b = 0; b < out.rows; ++b) {
    const auto k = static_cast<int64_t>(key.uniform(static_cast<uint64_t>(b), 0, 0) *
                                        static_cast<double>(size_));
    const int64_t slot = slot_of(k);
    out.drawn[static_cast<size_t>(b)] = k;
    for (int t = 0; t <= T; ++t)
      std::memcpy(out.obs.data() + (static_cast<int64_t>(t) * out.rows + b) * N * d, obs(slot, t),
                  nd);
    for (int t = 0; t < T; ++t) {
      const int64_t row = (static_cast<int64_t>(t) * out.rows + b) * N;
      std::memcpy(out.actions.data() + row, actions(slot, t), sizeof(int32_t) * N);
      std::memcpy(out.rewards.data() + row, rewards(slot, t), sizeof(float) * N);
      out.terminated[static_cast<int64_t>(t) * out.rows + b] =
          terminated_[static_cast<size_t>(slot * T + t)] != 0 ? 1.0f : 0.0f;
    }
  }
}

int64_t ReplayBuffer::slots_in_use() const {
  // Slots are claimed in order from 0, so everything ever written lies below this bound.
  return std::min<int64_t>(config_.capacity, pushed_ + (writing_ ? config_.envs : 0));
}

namespace {

Tensor tensor_of(DType dtype, std::initializer_list<int64_t> dims, const void* data, size_t bytes) {
  Tensor t(dtype, Shape(dims));
  std::memcpy(t.data<std::byte>(), data, bytes);
  return t;
}

Status read_tensor(const StateDict& dict, const std::string& name, DType dtype, const Shape& shape,
                   void* out, size_t bytes) {
  auto it = dict.tensors.find(name);
  if (it == dict.tensors.end()) return Status::error("replay state: missing tensor '" + name + "'");
  if (it->second.dtype() != dtype || it->second.shape() != shape)
    return Status::error("replay state: tensor '" + name + "' is " +
                         std::string(it->second.type_key()) + " " + it->second.shape().to_string() +
                         ", expected " + std::string(dtype_type_key(dtype)) + " " +
                         shape.to_string());
  std::memcpy(out, it->second.data<std::byte>(), bytes);
  return Status();
}

}  // namespace

void ReplayBuffer::save(StateDict& dict, const std::string& p) const {
  const int64_t S = slots_in_use();
  const int64_t T = config_.episode_length, N = config_.agents, d = config_.obs_dim;
  dict.ints[p + ".size"] = size_;
  dict.ints[p + ".head"] = head_;
  dict.ints[p + ".pushed"] = pushed_;
  dict.ints[p + ".slots"] = S;
  dict.ints[p + ".capacity"] = config_.capacity;
  if (S == 0) return;
  dict.tensors[p + ".obs"] =
      tensor_of(DType::kF32, {S, (T + 1) * N, d}, obs_.data(), sizeof(float) * S * (T + 1) * N * d);
  dict.tensors[p + ".actions"] =
      tensor_of(DType::kI32, {S, T * N}, actions_.data(), sizeof(int32_t) * S * T * N);
  dict.tensors[p + ".rewards"] =
      tensor_of(DType::kF32, {S, T * N}, rewards_.data(), sizeof(float) * S * T * N);
  dict.tensors[p + ".terminated"] =
      tensor_of(DType::kI32, {S, T}, terminated_.data(), sizeof(int32_t) * S * T);
}

Status ReplayBuffer::load(const StateDict& dict, const std::string& p) {
  int64_t size = 0, head = 0, pushed = 0, S = 0;
  MF_RETURN_IF_ERROR(dict.get_int(p + ".size", size));
  MF_RETURN_IF_ERROR(dict.get_int(p + ".head", head));
  MF_RETURN_IF_ERROR(dict.get_int(p + ".pushed", pushed));
  MF_RETURN_IF_ERROR(dict.get_int(p + ".slots", S));
  const int64_t cap = config_.capacity;
  int64_t saved_cap = 0;
  MF_RETURN_IF_ERROR(dict.get_int(p + ".capacity", saved_cap));
  if (saved_cap != cap)
    return Status::error("replay state: saved by a buffer of " + std::to_string(saved_cap) +
                         " episodes, this one holds " + std::to_string(cap));
  if (size < 0 || size > cap || head < 0 || head >= cap || pushed < size || S < 0 || S > cap ||
      size > S)
    return Status::error("replay state: size " + std::to_string(size) + ", head " +
                         std::to_string(head) + ", pushed " + std::to_string(pushed) + ", slots " +
                         std::to_string(S) + " do not fit a buffer of " + std::to_string(cap) +
                         " episodes");
  clear();
  if (S > 0) {
    const int64_t T = config_.episode_length, N = config_.agents, d = config_.obs_dim;
    std::vector<float> obs(static_cast<size_t>(cap * (T + 1) * N * d), 0.0f);
    std::vector<float> rew(static_cast<size_t>(cap * T * N), 0.0f);
    std::vector<int32_t> act(static_cast<size_t>(cap * T * N), 0),
        term(static_cast<size_t>(cap * T), 0);
    MF_RETURN_IF_ERROR(read_tensor(dict, p + ".obs", DType::kF32, Shape({S, (T + 1) * N, d}),
                                   obs.data(), sizeof(float) * S * (T + 1) * N * d));
    MF_RETURN_IF_ERROR(read_tensor(dict, p + ".actions", DType::kI32, Shape({S, T * N}), act.data(),
                                   sizeof(int32_t) * S * T * N));
    MF_RETURN_IF_ERROR(read_tensor(dict, p + ".rewards", DType::kF32, Shape({S, T * N}), rew.data(),
                                   sizeof(float) * S * T * N));
    MF_RETURN_IF_ERROR(read_tensor(dict, p + ".terminated", DType::kI32, Shape({S, T}), term.data(),
                                   sizeof(int32_t) * S * T));
    // The learner indexes Q values by the stored actions: a checkpoint whose checksums hold but
    // whose actions do not fit the env is refused here, not found out of range mid-update.
    const int64_t A = config_.actions;
    for (size_t i = 0; A > 0 && i < static_cast<size_t>(S * T * N); ++i)
      if (act[i] < 0 || act[i] >= A)
        return Status::error("replay state: tensor '" + p + ".actions' holds action " +
                             std::to_string(act[i]) + " at element " + std::to_string(i) +
                             "; the env has " + std::to_string(A) + " actions (0 .. " +
                             std::to_string(A - 1) + ")");
    for (size_t i = 0; i < static_cast<size_t>(S * T); ++i)
      if (term[i] != 0 && term[i] != 1)
        return Status::error("replay state: tensor '" + p + ".terminated' holds " +
                             std::to_string(term[i]) + " at element " + std::to_string(i) +
                             "; termination flags are 0 or 1");
    obs_ = std::move(obs);
    rewards_ = std::move(rew);
    actions_ = std::move(act);
    terminated_ = std::move(term);
  }
  size_ = size;
  head_ = head;
  pushed_ = pushed;
  return Status();
}

}  // namespace mf::rl
