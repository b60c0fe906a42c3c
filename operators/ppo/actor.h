// Shared-parameter PPO actor: one MLP applied to every agent row (own observation, optionally
// plus a one-hot agent id), a categorical policy over the actions, and its own Adam optimiser.
// With config.actor_entities the MLP reads an entity encoder's mu of the observation (plus the
// id) instead of the observation itself.
// The actor and the critic are separate objects with separate ParamStores, optimisers, tapes and
// scratch, so their updates may run concurrently on two threads.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string_view>
#include <vector>

#include "base/counter_rng.h"
#include "base/state_dict.h"
#include "operators/nn/modules.h"
#include "operators/nn/optim.h"
#include "operators/ppo/config.h"
#include "operators/ppo/update_blocks.h"
#include "operators/rl/minibatch.h"
#include "operators/rl/rollout_buffer.h"
#include "operators/rl/running_norm.h"

namespace mf::ppo {

struct ActorStats {
  double policy_loss = 0.0;  // -mean(min(r A, clip(r) A))
  double entropy = 0.0;      // mean policy entropy
  double approx_kl = 0.0;    // mean(old_logp - logp)
  double clip_fraction = 0.0;
  double grad_norm = 0.0;   // before clipping
  int64_t minibatches = 0;  // number of gradient steps these stats average over
};

class PpoActor {
 public:
  // Parameters initialised from counter streams keyed by (seed, "ppo.actor.init").
  PpoActor(const PpoConfig& config, const TaskShape& shape, uint64_t seed);
  PpoActor(const PpoActor&) = delete;
  ~PpoActor();

  // Validation's memory estimate: held = its parameters, their gradients and Adam's two moments
  // (and with update_blocks > 1 one gradient buffer per block); saved = the parameters and
  // moments save_state copies. Not counted: the tapes and minibatch scratch, which the first
  // update sizes for its minibatch.
  static nn::NetworkBytes bytes_for(const PpoConfig& config, const TaskShape& shape);
  // The held bytes, measured on this object.
  int64_t allocated_bytes() const;
  PpoActor& operator=(const PpoActor&) = delete;

  int input_dim() const { return in_dim_; }
  const TaskShape& shape() const { return shape_; }
  const PpoConfig& config() const { return config_; }

  // Acting on agent rows [begin, end) of `input` (full-batch base pointer, row r = e*N + i).
  // Stochastic: row r samples with u = key.uniform(first_env + e, i, 0) (inverse CDF; first_env:
  // the job's index of env 0, data-parallel training). greedy: argmax.
  // log_probs (may be null) receives log pi(a | o). Reads parameters only; uses ws as scratch,
  // so concurrent calls on disjoint rows with distinct workspaces are safe. No allocation once
  // ws has seen the block size.
  void act_rows(int begin, int end, const float* input, rng::StreamKey key, bool greedy,
                int32_t* actions, float* log_probs, nn::Workspace<float>& ws,
                int first_env = 0) const;
  // Logits of rows [begin, end) (for tests and diagnostics); valid until ws is reused.
  nn::CMatMap<float> logits_rows(int begin, int end, const float* input,
                                 nn::Workspace<float>& ws) const;

  // One minibatch: loss and gradients (into params().grads(); they are zeroed first).
  ActorStats compute_gradients(const float* input, int rows, const int32_t* actions,
                               const float* old_log_probs, const float* advantages);
  // Gradient-norm clipping (max_grad_norm) and one Adam step; returns the norm before clipping.
  double apply_gradients();
  // PPO epochs over a filled rollout buffer whose obs slots hold actor inputs and whose
  // advantages are computed. Minibatch permutations come from (seed, "rl.minibatch", update,
  // epoch), identical to the critic's. Reads the buffer only. With update_blocks > 1 each
  // minibatch's gradient is computed in fixed env blocks (update_blocks.h) run by `run`; the
  // buffer's env count must be a multiple of update_blocks.
  ActorStats train(rl::RolloutBuffer& buffer, uint64_t seed, uint64_t update,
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

  // Parameters under prefix + "params/", optimiser under prefix + "opt/".
  void save_state(StateDict& dict, std::string_view prefix) const;
  Status load_state(const StateDict& dict, std::string_view prefix);

 private:
  PpoConfig config_;
  TaskShape shape_;
  int in_dim_;
  nn::ParamStore<float> store_;
  std::optional<nn::LayerNorm<float>> in_ln_;   // config().feature_norm
  std::optional<gacrl::EntityInput> entities_;  // config().actor_entities
  nn::Mlp<float> net_;
  nn::Adam<float> opt_;
  nn::Tape<float> tape_;
  rl::RunningNorm in_norm_, in_pending_;
  nn::Buffer<float> mb_norm_;
  const float* normalized(const float* input, int64_t rows, float* scratch) const;
  // Minibatch scratch (grow-only).
  nn::Buffer<float> mb_input_, mb_logp_, mb_adv_, mb_ent_;
  nn::Buffer<int32_t> mb_actions_;
  std::optional<rl::MinibatchSampler> sampler_;  // sized at the first train()

  // The per-row terms of the loss on `rows` minibatch rows, put on tape t: log-probabilities,
  // ratios, min(r A, clip(r) A) and entropies. compute_gradients takes their means, an update
  // block their sums over the minibatch's row count.
  struct RowTerms {
    nn::Var logp, ratio, surrogate, entropy;
  };
  RowTerms row_terms(nn::Tape<float>& t, const float* input, int rows, const int32_t* actions,
                     const float* old_log_probs, const float* advantages, float* norm_scratch,
                     float* entity_scratch) const;
  size_t entity_floats(int64_t rows) const;  // the entity scratch of `rows` rows (0: none)
  // Adds the rows' old_logp - logp to *kl and the count of ratios outside the clip to *clipped.
  void add_kl_and_clipped(const nn::Tape<float>& t, const RowTerms& terms, int rows,
                          const float* old_log_probs, double* kl, double* clipped) const;

  // update_blocks > 1: one tape, gradient buffer and scratch per env block.
  struct Block;
  UpdateBlocks<Block> blocks_;
  void compute_block(int k);  // block k of blocks_'s current minibatch
  ActorStats train_in_blocks(rl::RolloutBuffer& buffer, uint64_t seed, uint64_t update,
                             const BlockRunner& run);
  void train_one_tape(rl::RolloutBuffer& buffer, uint64_t seed, uint64_t update, ActorStats& total);
};

}  // namespace mf::ppo
