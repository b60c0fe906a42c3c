// GACRL's central critic with its optimiser and value normaliser: values for a step's agent rows
// and the value regression over a rollout. Minibatches are drawn over (step, env) units with all
// N agents of each, since the critic pools the team; the targets are the rollout's returns,
// normalised by a running value normaliser (MAPPO's ValueNorm order: the returns join the
// statistics first), and the loss is the Huber loss (or MSE when huber_delta is 0).
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include "base/state_dict.h"
#include "operators/gacrl/critic.h"
#include "operators/nn/optim.h"
#include "operators/rl/minibatch.h"
#include "operators/rl/running_norm.h"

namespace mf::gacrl {

struct CriticLearnerConfig {
  CriticConfig critic;
  EntityLayout layout;
  double lr = 7e-4;
  double huber_delta = 10.0;  // 0 = MSE
  bool value_norm = true;
  double max_grad_norm = 10.0;
  int epochs = 5;
  int minibatches = 4;
};

// One rollout's critic inputs: steps x envs x agents rows (row (t * E + e) * N + i).
struct ValueRolloutView {
  int steps = 0, envs = 0, agents = 0;
  const float* obs = nullptr;      // [rows, layout.obs_width]
  const float* returns = nullptr;  // per agent row, return scale
};

struct CriticStats {
  double value_loss = 0, grad_norm = 0;
  int64_t minibatches = 0;
};

// Scratch of one values() call (one per concurrent row block).
struct ValueWorkspace {
  nn::Tape<float> tape;
  std::vector<float> entities;
  std::vector<int32_t> entity_row, env_row;
};

class CriticLearner {
 public:
  CriticLearner(const CriticLearnerConfig& c, uint64_t seed);
  // Validation's memory estimate: held = parameters, gradients and Adam's two moments; saved =
  // the parameters and moments save_state copies. Not counted: tapes and scratch, which the
  // first update sizes for its minibatch.
  static nn::NetworkBytes bytes_for(const CriticLearnerConfig& c);
  // The held bytes, measured on this object.
  int64_t allocated_bytes() const { return store_.allocated_bytes() + adam_.allocated_bytes(); }
  // Values (critic scale: normalised when value_norm) of `envs` envs' agent rows.
  void values(const float* obs, int envs, int agents, float* out, ValueWorkspace& ws) const;
  CriticStats train(const ValueRolloutView& r, uint64_t seed, uint64_t update);
  // The normaliser the rollout's values are denormalised with (nullptr when off).
  const rl::RunningNorm* value_norm() const { return c_.value_norm ? &norm_ : nullptr; }
  void set_lr(double lr) { adam_.set_lr(lr); }
  nn::ParamStore<float>& params() { return store_; }
  const CriticLearnerConfig& config() const { return c_; }
  void save_state(StateDict& dict) const;
  Status load_state(const StateDict& dict);

 private:
  CriticLearnerConfig c_;
  nn::ParamStore<float> store_;
  Critic<float> critic_;
  nn::Adam<float> adam_;
  rl::RunningNorm norm_;
  ValueWorkspace ws_;  // the update's
  std::vector<float> obs_rows_, targets_;
  std::optional<rl::MinibatchSampler> sampler_;
};

}  // namespace mf::gacrl
