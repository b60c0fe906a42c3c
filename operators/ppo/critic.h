// PPO critic: one MLP value per agent row. MAPPO feeds it the env's global state plus a one-hot
// agent id (centralised), IPPO the agent's own observation; the class is the same, only the
// input width differs (see inputs.h). Outputs are in the value normaliser's normalised scale
// when use_value_norm (MAPPO's ValueNorm: rl::RunningNorm::value_norm()), else return scale.
// Loss: Huber(delta) on the normalised return, optionally maxed with the clipped-value loss
// (max(L(v), L(v_old + clip(v - v_old, -c, c))), MAPPO's value clipping).
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string_view>
#include <vector>

#include "base/state_dict.h"
#include "operators/nn/modules.h"
#include "operators/nn/optim.h"
#include "operators/ppo/config.h"
#include "operators/ppo/update_blocks.h"
#include "operators/rl/minibatch.h"
#include "operators/rl/rollout_buffer.h"
#include "operators/rl/running_norm.h"

namespace mf::ppo {

struct CriticStats {
  double value_loss = 0.0;
  double grad_norm = 0.0;      // before clipping
  double clip_fraction = 0.0;  // rows whose clipped loss was strictly the larger one
  int64_t minibatches = 0;
};

class PpoCritic {
 public:
  PpoCritic(const PpoConfig& config, const TaskShape& shape, uint64_t seed);
  PpoCritic(const PpoCritic&) = delete;
  ~PpoCritic();

  // Validation's memory estimate: held = its parameters, their gradients and Adam's two moments
  // (and with update_blocks > 1 one gradient buffer per block); saved = the parameters and
  // moments save_state copies. Not counted: the tapes and minibatch scratch, which the first
  // update sizes for its minibatch.
  static nn::NetworkBytes bytes_for(const PpoConfig& config, const TaskShape& shape);
  // The held bytes, measured on this object.
  int64_t allocated_bytes() const;
  PpoCritic& operator=(const PpoCritic&) = delete;

  int input_dim() const { return in_dim_; }
  const PpoConfig& config() const { return config_; }

  // values[r] for rows [begin, end) of input (full-batch base pointers). Reads parameters only.
  void values_rows(int begin, int end, const float* input, float* values,
                   nn::Workspace<float>& ws) const;

  // The value normaliser (used when config().use_value_norm), or nullptr.
  const rl::RunningNorm* value_norm() const { return config_.use_value_norm ? &norm_ : nullptr; }
  rl::RunningNorm& value_norm_mut() { return norm_; }

  // One minibatch: returns in return scale, old_values as stored (critic scale). Gradients go
  // into params().grads() (zeroed first). Does not update the normaliser.
  CriticStats compute_gradients(const float* input, int rows, const float* returns,
                                const float* old_values);
  double apply_gradients();
  // Folds all returns of the buffer into the normaliser once, then runs the PPO epochs with the
  // same minibatch permutations as the actor. Reads the buffer only. With update_blocks > 1
  // each minibatch's gradient is computed in fixed env blocks run by `run` (update_blocks.h).
  CriticStats train(rl::RolloutBuffer& buffer, uint64_t seed, uint64_t update,
                    const BlockRunner& run = run_blocks_in_order);

  // Input normalisation (config().normalize_inputs): folds raw input rows into pending
  // statistics; commit_input_stats() makes them live (call after the update that used the
  // rollout). Without normalisation both are no-ops.
  void observe_inputs(const float* input, int64_t rows);
  void commit_input_stats();
  const rl::RunningNorm& input_norm() const { return in_norm_; }

  void set_lr(double lr) { opt_.set_lr(lr); }
  // Data-parallel training: rank `rank` of `size` computes its share of the update blocks
  // (UpdateBlocks::set_ranks; size divides update_blocks).
  void set_ranks(int rank, int size, Collective::Channel* channel);
  nn::ParamStore<float>& params() { return store_; }
  const nn::ParamStore<float>& params() const { return store_; }
  nn::Adam<float>& optimizer() { return opt_; }

  // prefix + "params/", prefix + "opt/", value normaliser as scalars under prefix + "value_norm/".
  void save_state(StateDict& dict, std::string_view prefix) const;
  Status load_state(const StateDict& dict, std::string_view prefix);

 private:
  PpoConfig config_;
  TaskShape shape_;
  int in_dim_;
  nn::ParamStore<float> store_;
  std::optional<nn::LayerNorm<float>> in_ln_;  // config().feature_norm
  nn::Mlp<float> net_;
  nn::Adam<float> opt_;
  rl::RunningNorm norm_;
  nn::Tape<float> tape_;
  rl::RunningNorm in_norm_, in_pending_;
  nn::Buffer<float> mb_norm_;
  const float* normalized(const float* input, int64_t rows, float* scratch) const;
  nn::Buffer<float> mb_input_, mb_returns_, mb_values_, mb_targets_;
  std::optional<rl::MinibatchSampler> sampler_;

  // The per-row loss on `rows` minibatch rows, put on tape t (targets: the returns normalised
  // when ValueNorm is on): Huber, or the larger of it and the clipped one. compute_gradients takes
  // the mean, an update block the sum over the minibatch's row count.
  struct RowTerms {
    nn::Var loss, unclipped, clipped;
  };
  RowTerms row_terms(nn::Tape<float>& t, const float* input, int rows, const float* returns,
                     const float* old_values, float* targets, float* norm_scratch) const;
  // Rows whose clipped loss is strictly the larger (0 without value clipping).
  double clipped_rows(const nn::Tape<float>& t, const RowTerms& terms, int rows) const;

  // update_blocks > 1: one tape, gradient buffer and scratch per env block.
  struct Block;
  UpdateBlocks<Block> blocks_;
  void compute_block(int k);  // block k of blocks_'s current minibatch
  void train_in_blocks(rl::RolloutBuffer& buffer, uint64_t seed, uint64_t update,
                       const BlockRunner& run, CriticStats& total);
  void train_one_tape(rl::RolloutBuffer& buffer, uint64_t seed, uint64_t update,
                      CriticStats& total);
};

}  // namespace mf::ppo
