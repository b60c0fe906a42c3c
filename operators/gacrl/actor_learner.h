// GACRL's actor with its optimiser: acting on a step's agent rows and the PPO-style update over a
// rollout. Minibatches are drawn over (step, env) units with all N agents of each, since the
// gradient crosses agents through the messages; each unit's radius graph is rebuilt from the
// agents' own positions in the stored observations, and the message noise of row (t, e, i) is
// keyed by the id t * E * N + e * N + i both when acting and in the update, so the policy ratio
// compares the same messages. Loss: clipped surrogate - entropy_coef * entropy + vae_coef * VAE
// loss (the sampled z enters only the VAE term).
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include "base/counter_rng.h"
#include "base/state_dict.h"
#include "operators/gacrl/policy.h"
#include "operators/nn/optim.h"
#include "operators/rl/minibatch.h"

namespace mf::gacrl {

struct ActorConfig {
  PolicyConfig policy;
  EntityLayout layout;      // the observation's entities
  int position_offset = 2;  // own position in the observation row (simple_spread: p_i at 2)
  float radius = 1.5f;
  double lr = 7e-4;
  double clip = 0.2;
  double entropy_coef = 0.01;
  double vae_coef = 0.1;
  double beta = 1.0;  // KL weight inside the VAE loss
  double max_grad_norm = 10.0;
  int epochs = 5;
  int minibatches = 4;
};

// One rollout, read in place: steps x envs x agents rows (row (t * E + e) * N + i).
struct RolloutView {
  int steps = 0, envs = 0, agents = 0;
  const float* obs = nullptr;  // [rows, layout.obs_width]
  const int32_t* actions = nullptr;
  const float* log_probs = nullptr;   // at acting time
  const float* advantages = nullptr;  // per agent row
};

struct ActorStats {
  double policy_loss = 0, entropy = 0, vae_loss = 0, approx_kl = 0, grad_norm = 0;
  int64_t minibatches = 0;
};

class ActorLearner {
 public:
  ActorLearner(const ActorConfig& c, uint64_t seed);
  // Validation's memory estimate: held = parameters, gradients and Adam's two moments; saved =
  // the parameters and moments save_state copies. Not counted: tapes and scratch, which the
  // first update sizes for its minibatch.
  static nn::NetworkBytes bytes_for(const ActorConfig& c);
  // The held bytes, measured on this object.
  int64_t allocated_bytes() const { return store_.allocated_bytes() + adam_.allocated_bytes(); }
  // Actions (sampled, or argmax when greedy) and log-probabilities for the E * N rows of step t.
  // Messages from message_key with ids t * E * N + row (hard, at `temperature`).
  void act(const float* obs, int envs, int agents, int step, double temperature,
           rng::StreamKey message_key, rng::StreamKey action_key, bool greedy, int32_t* actions,
           float* log_probs);
  // PPO epochs over the rollout (minibatch permutations from (seed, "rl.minibatch", update,
  // epoch) over the T * E units), the same message keys as acting.
  ActorStats train(const RolloutView& r, double temperature, rng::StreamKey message_key,
                   uint64_t seed, uint64_t update);
  nn::ParamStore<float>& params() { return store_; }
  const ActorConfig& config() const { return c_; }
  const Policy<float>& policy() const { return policy_; }
  // Per-update settings from schedules (lr) and adaptive exploration (entropy coefficient).
  void set_lr(double lr) { adam_.set_lr(lr); }
  void set_entropy_coef(double c) { c_.entropy_coef = c; }
  void save_state(StateDict& dict) const;
  Status load_state(const StateDict& dict);

 private:
  // Entities, segments, graph and message ids of the (step, env) units u = t * E + e, into the
  // scratch.
  // Unit u's N observation rows are at obs + (u - unit_base) * N * obs_width.
  void prepare(const float* obs, std::span<const int32_t> units, int unit_base, int agents);
  ActorConfig c_;
  nn::ParamStore<float> store_;
  Policy<float> policy_;
  nn::Adam<float> adam_;
  nn::Tape<float> tape_;
  // scratch (grow-only)
  std::vector<float> obs_rows_, entities_, positions_, adv_, old_logp_;
  std::vector<int32_t> entity_row_, actions_, all_units_;
  std::vector<uint64_t> ids_;
  RadiusGraph graph_;
  std::optional<rl::MinibatchSampler> sampler_;
};

}  // namespace mf::gacrl
