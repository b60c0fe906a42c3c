// Episode-major replay for off-policy learners (QMIX; GACRL variants). A slot holds one whole
// episode of one env: T + 1 observation sets [N, obs_dim] (the last is the post-episode
// observation), T joint actions [N], T per-agent rewards [N] and T termination flags. Nothing is
// stored twice: the next observation of step t is observation t + 1 of the same slot, and the
// global state of a step is its N observations side by side (simple_spread's state()), which is
// exactly how a sampled batch lays them out (row b of the [B, N * obs_dim] view of `obs`).
//
// Writing follows the schedule: begin_episodes() claims the next E slots (one per env; when the
// ring is full the oldest E episodes leave the sampleable set first), write_step() fills step t of
// all E, write_final() the post-episode observation, commit() makes them sampleable. Sampling is
// uniform with replacement over the committed transitions (MLP agents) or episodes (recurrent
// agents), driven only by a caller's counter-based StreamKey, so a resumed run that passes the
// same keys draws exactly what an uninterrupted one would. Storage is allocated on the first
// begin_episodes() or load (an evaluation run that never stores allocates nothing); writing and
// sampling never allocate.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "base/counter_rng.h"
#include "base/state_dict.h"
#include "base/status.h"
#include "operators/rl/rl_types.h"

namespace mf::rl {

struct ReplayConfig {
  int capacity = 0;        // episodes (slots); writing needs capacity >= envs
  int episode_length = 0;  // T, steps per episode
  int envs = 1;            // E, episodes written together
  int agents = 0;          // N
  int obs_dim = 0;
  int actions = 0;  // discrete actions per agent, checked when a state is loaded; 0: unchecked
  std::string check() const;  // empty when valid
  // Empty when E episodes fit at once (writing needs it; a buffer that is only loaded or sampled,
  // e.g. in an evaluation with more envs, does not).
  std::string check_writable() const;
  int64_t floats_per_slot() const {
    return static_cast<int64_t>(episode_length + 1) * agents * obs_dim;
  }
};

// Transitions: row b of the batch is one (episode, step); agent rows b * N + i.
struct TransitionBatch {
  TransitionBatch(const ReplayConfig& config, int max_batch);
  int rows = 0;                  // B
  RowMatrixF obs, next_obs;      // [B*N, obs_dim]; as [B, N*obs_dim] the states
  std::vector<int32_t> actions;  // [B*N]
  Eigen::VectorXf rewards;       // [B*N]
  Eigen::VectorXf terminated;    // [B], 1 where step t ended the episode by termination
  std::vector<int64_t> drawn;    // [B] flat transition index k * T + t among committed ones
};

// Whole episodes, time-major: obs row (t * B + b) * N + i, t = 0 .. T.
struct EpisodeBatch {
  EpisodeBatch(const ReplayConfig& config, int max_batch);
  int rows = 0;                  // B
  RowMatrixF obs;                // [(T+1)*B*N, obs_dim]
  std::vector<int32_t> actions;  // [T*B*N]
  Eigen::VectorXf rewards;       // [T*B*N]
  Eigen::VectorXf terminated;    // [T*B]
  std::vector<int64_t> drawn;    // [B] committed-episode index k (0 = oldest)
};

class ReplayBuffer {
 public:
  explicit ReplayBuffer(const ReplayConfig& config);  // config must pass check()
  // What allocate() (the first stored step) takes for `config` (INT64_MAX when that overflows),
  // for the memory estimate before anything opens; and what this buffer's vectors hold now
  // (0 before allocate): equal once allocated.
  static int64_t bytes_for(const ReplayConfig& config);
  int64_t bytes() const;

  const ReplayConfig& config() const { return config_; }
  int64_t size() const { return size_; }  // committed episodes, <= capacity
  int64_t transitions() const { return size_ * config_.episode_length; }
  int64_t total_pushed() const { return pushed_; }  // episodes ever committed
  int64_t head() const { return head_; }            // the next slot to write
  bool writing() const { return writing_; }
  bool allocated() const { return !obs_.empty(); }
  void clear();

  // Claims the next E slots (allocating the storage the first time). Error if already writing
  // or if check_writable() fails.
  Status begin_episodes();
  // Step t < T of the E episodes being written: obs [E*N, obs_dim], actions / rewards [E*N],
  // terminated [E] (nonzero = true termination; 0 for a time-limit truncation, so the target
  // bootstraps from the next observation).
  Status write_step(int t, const float* obs, const int32_t* actions, const float* rewards,
                    const int32_t* terminated);
  // The post-episode observation [E*N, obs_dim] (observation T).
  Status write_final(const float* obs);
  // Drops the episodes being written (a schedule episode that ended without commit, e.g. an
  // evaluation): their slots stay out of the sampleable set until written again.
  void abandon_open() { writing_ = false; }
  // Makes the E episodes sampleable. Error unless every step and the final observation were
  // written since begin_episodes().
  Status commit();

  // batch transitions (clamped to out's max batch), uniform with replacement over the committed
  // ones: draw b uses key.uniform(b, 0, 0). An empty buffer yields out.rows = 0.
  void sample_transitions(rng::StreamKey key, int batch, TransitionBatch& out) const;
  // batch whole episodes, the same way.
  void sample_episodes(rng::StreamKey key, int batch, EpisodeBatch& out) const;

  // The slot of committed episode k (0 = oldest) and its stored data.
  int64_t slot_of(int64_t k) const;
  const float* obs(int64_t slot, int t) const;  // [N, obs_dim] of step t (0 .. T)
  const int32_t* actions(int64_t slot, int t) const;
  const float* rewards(int64_t slot, int t) const;

  // The committed episodes in storage order with head, size and the pushed count, under
  // prefix + "." (tensors obs [S, (T+1)*N, obs_dim], actions / rewards [S, T*N], terminated
  // [S, T], S = the highest slot in use + 1). Only committed data is saved: a checkpoint taken
  // while writing holds the state before begin_episodes() (the schedule rewrites those steps).
  void save(StateDict& dict, const std::string& prefix) const;
  // Restores exactly what save wrote; errors name the entry and the expected shape.
  Status load(const StateDict& dict, const std::string& prefix);

 private:
  void allocate();
  int64_t slots_in_use() const;

  ReplayConfig config_;
  int64_t size_ = 0, head_ = 0, pushed_ = 0;
  bool writing_ = false;
  int steps_written_ = 0;
  bool final_written_ = false;
  std::vector<float> obs_, rewards_;
  std::vector<int32_t> actions_, terminated_;
};

}  // namespace mf::rl
