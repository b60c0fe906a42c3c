// Hyper-parameters of the shared PPO machinery (MAPPO and IPPO). Defaults follow the MAPPO
// paper's MPE settings (Yu et al. 2022) where this library implements the same piece.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "operators/gacrl/entity_input.h"

namespace mf::ppo {

// Where the two algorithms differ: the critic's input.
enum class CriticKind : uint8_t {
  kCentralised,  // MAPPO: global state (all agents' observations) + agent-id one-hot, per agent row
  kIndependent,  // IPPO: the agent's own observation (+ optional agent-id one-hot)
};

struct NetConfig {
  int hidden = 64;
  int layers = 2;  // hidden layers
};

struct PpoConfig {
  CriticKind critic = CriticKind::kCentralised;
  NetConfig actor_net;
  NetConfig critic_net;
  bool actor_agent_id = false;  // append a one-hot agent id to the actor's observation
  // Set: the actor's MLP reads the mean-pooled latent of an entity encoder over the observation
  // (gacrl::EntityInput), plus the id when actor_agent_id is set, instead of the observation.
  std::optional<gacrl::EntityTrunk> actor_entities;
  bool critic_agent_id = false;   // IPPO only (MAPPO's centralised critic always has it)
  double policy_out_gain = 0.01;  // orthogonal gain of the policy logits layer
  // Input normalisation. Both are off by default: simple_spread's observations are already O(1)
  // (positions in [-1, 1], velocities below ~2), and each normaliser measurably hurt
  // (docs/learning.md, experiments g8, g9, L1-L3):
  //  - feature_norm: MAPPO's feature normalisation, a LayerNorm (learned gain and bias, per-row
  //    statistics) on the actor and critic inputs. Stable, but it divides every observation by
  //    its own spread, hiding how far the agent is from everything; it learned more slowly.
  //  - normalize_inputs: running mean/std per feature (clipped to +-10), frozen during a rollout
  //    and its update, then the rollout's inputs are folded in (observe_inputs /
  //    commit_input_stats). Each commit moves the policy outside PPO's trust region; with 16
  //    envs per update MAPPO collapsed with it.
  bool feature_norm = false;
  bool normalize_inputs = false;

  double lr_actor = 7e-4;
  double lr_critic = 7e-4;
  double adam_eps = 1e-5;
  double clip = 0.2;        // surrogate ratio clip
  double value_clip = 0.2;  // value clipping around the rollout's values (normalised scale)
  // Off by default: with ValueNorm, clipping around values predicted under the previous
  // statistics let IPPO's critic fall behind its moving targets and the policy collapse
  // (agents flying off); without it MAPPO learns as well and IPPO stably (docs/learning.md,
  // experiments g4-g7). Andrychowicz et al. 2021 also found value clipping unhelpful.
  bool use_value_clip = false;
  double huber_delta = 10.0;
  // ValueNorm (MAPPO's running normaliser of the value targets, rl::RunningNorm::value_norm()).
  // Off by default: every return here bootstraps from the critic (all episodes are truncated),
  // so the normaliser's statistics feed back into the returns it is updated with; once the
  // critic's normalised outputs spread wider than the targets the statistics grow geometrically
  // (IPPO seed 1 with a decaying learning rate: std 13 -> 2e7 within 250 updates, NaN at 3.5M
  // steps). Without it both algorithms learned as well or better (docs/learning.md, section 2).
  bool use_value_norm = false;
  double entropy_coef = 0.01;
  double value_coef = 1.0;
  double max_grad_norm = 10.0;  // <= 0 disables clipping
  int epochs = 10;
  int minibatches = 1;
  // Gradients of each minibatch in this many fixed blocks of envs, added in block order
  // (update_blocks.h): the blocks run on the executor's threads with the same bits for any
  // thread count. Must divide the env count. 1: one tape over the minibatch.
  int update_blocks = 1;
  double gamma = 0.99;
  double gae_lambda = 0.95;
  bool normalize_advantages = true;

  // "" or the first invalid field.
  std::string check() const;
};

// Shapes of one task: N agents, observation and state widths.
struct TaskShape {
  int agents = 3;
  int obs_dim = 18;    // per agent
  int state_dim = 54;  // per env (MAPPO critic); all agents' observations concatenated
  int actions = 5;
};

inline int actor_input_dim(const PpoConfig& c, const TaskShape& s) {
  return s.obs_dim + (c.actor_agent_id ? s.agents : 0);
}
inline int critic_input_dim(const PpoConfig& c, const TaskShape& s) {
  int base = c.critic == CriticKind::kCentralised ? s.state_dim : s.obs_dim;
  bool id = c.critic == CriticKind::kCentralised || c.critic_agent_id;
  return base + (id ? s.agents : 0);
}

}  // namespace mf::ppo
