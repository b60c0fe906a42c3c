// Transition replay ring buffer for off-policy learners (QMIX, GACRL variants). One transition is
// one env step of one env with all N agents: obs [N, obs_dim], state [state_dim], actions [N],
// rewards [N], next obs, next state, terminated. A time-limit truncation is stored with
// terminated = 0, so the target bootstraps from the next observation (correct truncation
// handling). When full, the oldest transitions are overwritten. Sampling is uniform with
// replacement from the counter-based stream (seed, "rl.replay", update, 0). Everything is
// allocated at construction.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "operators/rl/rl_types.h"

namespace mf::rl {

struct ReplayConfig {
  int capacity = 10000;  // transitions (env steps)
  int agents = 0;        // N
  int obs_dim = 0;
  int state_dim = 0;          // 0 = no global state stored
  std::string check() const;  // empty when valid
};

// Preallocated sample target of max_batch transitions; the first `rows` are valid.
struct ReplayBatch {
  ReplayBatch(const ReplayConfig& config, int max_batch);
  int rows = 0;
  RowMatrixF obs, next_obs;      // [B*N, obs_dim], row b*N + i
  RowMatrixF state, next_state;  // [B, state_dim]
  std::vector<int32_t> actions;  // [B*N]
  Eigen::VectorXf rewards;       // [B*N]
  Eigen::VectorXf terminated;    // [B], 1.0f or 0.0f
  std::vector<int32_t> slots;    // [B] ring slots drawn (for diagnostics / tests)
};

class ReplayBuffer {
 public:
  explicit ReplayBuffer(const ReplayConfig& config);  // config must pass check()

  const ReplayConfig& config() const { return config_; }
  int64_t size() const { return size_; }            // valid transitions, <= capacity
  int64_t total_pushed() const { return pushed_; }  // transitions ever pushed
  int64_t next_slot() const { return head_; }
  void clear();

  // Pushes E transitions (one per env) in env order, batched: obs/next_obs [E*N, obs_dim],
  // state/next_state [E, state_dim] (nullptr if state_dim == 0), actions/rewards [E*N],
  // terminated [E] (nonzero = true termination; 0 for truncation or continuing).
  void push(int envs, const float* obs, const float* state, const int32_t* actions,
            const float* rewards, const float* next_obs, const float* next_state,
            const uint8_t* terminated);

  // Draws batch transitions uniformly (with replacement) from the valid ones into out.
  // batch is clamped to out's max batch; an empty buffer yields out.rows = 0.
  void sample(uint64_t seed, uint64_t update, int batch, ReplayBatch& out) const;
  // Gathers the given ring slots (each < size(); batch <= out's max batch) into out.
  void gather(const int32_t* slots, int batch, ReplayBatch& out) const;

  // Read access to a stored slot.
  const float* obs(int64_t slot) const { return obs_.data() + slot * obs_stride_; }
  const int32_t* actions(int64_t slot) const { return actions_.data() + slot * config_.agents; }
  const float* rewards(int64_t slot) const { return rewards_.data() + slot * config_.agents; }

 private:
  ReplayConfig config_;
  int64_t obs_stride_, state_stride_;
  int64_t size_ = 0, head_ = 0, pushed_ = 0;
  std::vector<float> obs_, next_obs_, state_, next_state_, rewards_;
  std::vector<int32_t> actions_;
  std::vector<uint8_t> terminated_;
};

}  // namespace mf::rl
