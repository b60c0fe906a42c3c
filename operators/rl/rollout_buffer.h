// On-policy rollout buffer over T steps x E envs x N agents, for PPO-family learners
// (MAPPO, IPPO, GACRL). Per step it holds agent rows (row e*N + i): obs, optional per-agent critic
// input, optional recurrent hidden states, actions, log-probs, values, rewards, truncation
// bootstrap values; and env rows (row e): optional global state, terminated and truncated flags.
// All storage is float32/int32/uint8, contiguous and row-major, allocated at construction.
//
// Filling: either store(step) (copies) or write the slot pointers of step steps_stored() and
// commit_step() (zero-copy). After the last step set last_values(): V of the observation after
// the final step. Values are stored as the critic outputs them (normalised scale when a ValueNorm
// is used); compute_advantages() denormalises them with the given RunningNorm.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "operators/rl/rl_types.h"

namespace mf::rl {

class RunningNorm;

struct RolloutConfig {
  int steps = 0;   // T, capacity in steps
  int envs = 0;    // E
  int agents = 0;  // N
  int obs_dim = 0;
  int state_dim = 0;          // global state per env; 0 = not stored
  int critic_dim = 0;         // per-agent critic input; 0 = not stored
  int actor_hidden_dim = 0;   // recurrent actor state at the start of each step; 0 = none
  int critic_hidden_dim = 0;  // recurrent critic state at the start of each step; 0 = none

  int rows() const { return envs * agents; }
  // Empty when valid, otherwise what is wrong.
  std::string check() const;
};

// One step's data. Optional parts are nullptr exactly when their dimension is 0.
struct RolloutStep {
  const float* obs = nullptr;                // [E*N, obs_dim]
  const float* state = nullptr;              // [E, state_dim]
  const float* critic_input = nullptr;       // [E*N, critic_dim]
  const float* actor_hidden = nullptr;       // [E*N, actor_hidden_dim]
  const float* critic_hidden = nullptr;      // [E*N, critic_hidden_dim]
  const int32_t* actions = nullptr;          // [E*N]
  const float* log_probs = nullptr;          // [E*N]
  const float* values = nullptr;             // [E*N] V(s_t), critic scale
  const float* rewards = nullptr;            // [E*N]
  const uint8_t* terminated = nullptr;       // [E]
  const uint8_t* truncated = nullptr;        // [E]
  const float* truncation_values = nullptr;  // [E*N] V(s'_t) of the post-step obs, critic scale;
                                             // needed where truncated, nullptr = none truncated
};

// Preallocated gather target for one minibatch (max_rows agent samples). Only the first `rows`
// rows are valid after a gather; matrices of absent parts have 0 columns.
struct RolloutMinibatch {
  RolloutMinibatch(const RolloutConfig& config, int64_t max_rows);
  int64_t rows = 0;
  RowMatrixF obs, state, critic_input, actor_hidden, critic_hidden;
  std::vector<int32_t> actions;
  Eigen::VectorXf log_probs, values, advantages, returns;
};

class RolloutBuffer {
 public:
  explicit RolloutBuffer(const RolloutConfig& config);  // config must pass check()
  // What the constructor allocates for `config` (INT64_MAX when that overflows), for the memory
  // estimate before anything opens; and what this buffer's vectors hold: equal for a buffer
  // built from `config`.
  static int64_t bytes_for(const RolloutConfig& config);
  int64_t bytes() const;

  const RolloutConfig& config() const { return config_; }
  int steps_stored() const { return count_; }
  bool full() const { return count_ == config_.steps; }
  int64_t samples() const { return static_cast<int64_t>(count_) * config_.rows(); }
  // Env samples (shared-state critic rows) s = t*E + e.
  int64_t env_samples() const { return static_cast<int64_t>(count_) * config_.envs; }
  void clear() { count_ = 0; }

  // Copies one step into slot steps_stored(); returns false (and stores nothing) when full.
  bool store(const RolloutStep& step);
  // Marks slot steps_stored() (written through the pointers below) as filled.
  void commit_step() { ++count_; }

  // Slot pointers of step t (row-major). Optional parts return nullptr when not stored.
  float* obs(int t) { return at(obs_, t, obs_stride_); }
  float* state(int t) { return at(state_, t, state_stride_); }
  float* critic_input(int t) { return at(critic_, t, critic_stride_); }
  float* actor_hidden(int t) { return at(actor_h_, t, actor_h_stride_); }
  float* critic_hidden(int t) { return at(critic_h_, t, critic_h_stride_); }
  int32_t* actions(int t) { return actions_.data() + off(t); }
  float* log_probs(int t) { return log_probs_.data() + off(t); }
  float* values(int t) { return values_.data() + off(t); }
  float* rewards(int t) { return rewards_.data() + off(t); }
  float* truncation_values(int t) { return trunc_values_.data() + off(t); }
  uint8_t* terminated(int t) { return terminated_.data() + env_off(t); }
  uint8_t* truncated(int t) { return truncated_.data() + env_off(t); }
  float* last_values() { return last_values_.data(); }  // [E*N] V(s_T), critic scale

  const float* obs(int t) const { return at(obs_, t, obs_stride_); }
  const float* state(int t) const { return at(state_, t, state_stride_); }
  const int32_t* actions(int t) const { return actions_.data() + off(t); }
  const float* values(int t) const { return values_.data() + off(t); }
  const float* rewards(int t) const { return rewards_.data() + off(t); }
  const uint8_t* terminated(int t) const { return terminated_.data() + env_off(t); }
  const uint8_t* truncated(int t) const { return truncated_.data() + env_off(t); }

  // Results over the stored steps: [steps_stored() * E*N], in return (denormalised) scale.
  float* advantages() { return advantages_.data(); }
  const float* advantages() const { return advantages_.data(); }
  const float* returns() const { return returns_.data(); }
  // Eigen views [steps_stored(), E*N] of the results.
  ConstMatrixMapF advantages_matrix() const;
  ConstMatrixMapF returns_matrix() const;

  // GAE(lambda) over the stored steps with truncation bootstrapping (see gae.h). When value_norm
  // is given, values / truncation values / last values are denormalised first.
  void compute_advantages(float gamma, float lambda, const RunningNorm* value_norm = nullptr);
  // Discounted returns only (advantages = returns - values).
  void compute_returns(float gamma, const RunningNorm* value_norm = nullptr);
  // Advantage normalisation over all stored samples (or per agent).
  void normalize_advantages(bool per_agent = false, float epsilon = 1e-8f);

  // Data-parallel training (every rank holds a buffer of its own envs, the learners one of the
  // job's envs, where the rank's own rows and every rank's results are needed): pack() writes the
  // stored steps' inputs (everything but advantages and returns) in packed_bytes() bytes;
  // unpack_block() copies such bytes, packed by a buffer of `envs` envs with the same steps and
  // widths, into envs [first_env, first_env + envs) of this one and marks `steps` steps stored.
  size_t packed_bytes(int steps, int envs) const;
  void pack(std::byte* out) const;
  void unpack_block(const std::byte* in, int first_env, int envs, int steps);
  // The same for the stored steps' advantages and returns (after compute_advantages).
  size_t packed_result_bytes() const;
  void pack_results(std::byte* out) const;
  void unpack_results_block(const std::byte* in, int first_env, int envs, int steps);

  // Gathers agent samples s in [0, samples()), s = t*E*N + e*N + i, into mb (the env state row of
  // each sample goes to mb.state). idx.size() must not exceed the minibatch's max rows.
  void gather(std::span<const int32_t> idx, RolloutMinibatch& mb) const;
  // Gathers global-state rows of env samples s in [0, env_samples()), s = t*E + e, into dst
  // [idx.size(), state_dim] (for critics sampled over T*E). Requires state_dim > 0.
  void gather_env_states(std::span<const int32_t> idx, float* dst) const;

 private:
  size_t off(int t) const { return static_cast<size_t>(t) * rows_; }
  size_t env_off(int t) const { return static_cast<size_t>(t) * config_.envs; }
  static float* at(std::vector<float>& v, int t, size_t stride) {
    return stride == 0 ? nullptr : v.data() + static_cast<size_t>(t) * stride;
  }
  static const float* at(const std::vector<float>& v, int t, size_t stride) {
    return stride == 0 ? nullptr : v.data() + static_cast<size_t>(t) * stride;
  }
  // f(vector, width, per_agent_row) for each field pack() writes, in its order.
  template <class Self, class F>
  static void for_each_input(Self& b, F&& f);
  const float* values_in_return_scale(const RunningNorm* value_norm, const float** trunc,
                                      const float** last);

  RolloutConfig config_;
  size_t rows_;
  size_t obs_stride_, state_stride_, critic_stride_, actor_h_stride_, critic_h_stride_;
  int count_ = 0;
  std::vector<float> obs_, state_, critic_, actor_h_, critic_h_;
  std::vector<int32_t> actions_;
  std::vector<float> log_probs_, values_, rewards_, trunc_values_, last_values_;
  std::vector<uint8_t> terminated_, truncated_;
  std::vector<float> advantages_, returns_;
  std::vector<float> dn_values_, dn_trunc_, dn_last_;  // denormalised scratch
};

}  // namespace mf::rl
