// Graph wrappers of the shared PPO library (operators/ppo), registered under a plugin prefix.
// MAPPO and IPPO call register_ppo_plugin with their prefix and critic kind; everything else —
// resources, operators, contracts — is this one copy, so the actor contracts are identical
// across the two plugins and an IPPO -> MAPPO swap keeps the actor (the critic is rebuilt).
//
// Resources (slot name = suggested resource name):
//   <p>.actor   PpoActor + Adam. Params: env (a declared dependency: the resource providing
//               mf.env_shape whose agents and widths it takes; opened first, checked by
//               validation), hidden, layers, lr, clip, entropy_coef, epochs, minibatches,
//               max_grad_norm, feature_norm, normalize_inputs, seed_offset. State: the
//               library's state dict.
//   <p>.critic  PpoCritic (centralised for mappo, independent for ippo) + Adam + ValueNorm.
//               Params as the actor's plus value_clip, huber_delta, value_norm (ippo also
//               agent_id). State: the library's dict plus string "critic_kind"; loading a dict
//               of another kind keeps the fresh critic and logs "critic rebuilt".
//   <p>.rollout rl::RolloutBuffer of one episode (steps = the env's max_cycles, envs, agents);
//               params env (dependency as the actor's), gamma, gae_lambda,
//               normalize_advantages. No state between episodes. Actor and critic provide
//               mf.counter_source (gradient steps).
// Operators (E, N bound from the connected inputs):
//   <p>.act          obs [E,N,6N] -> actions i32 [E,N], log_probs [E,N]; reads actor; param
//                    greedy. Stream (seed, "ppo.act", episode, step). Shardable.
//   <p>.value        obs [E,N,6N] -> values [E,N] (critic scale); reads critic. Shardable.
//   <p>.store        obs, actions, log_probs, values, reward [E,N], truncated i32 [E] ->
//                    stored i32 [1]; writes rollout (cleared at step 0), reads actor and critic
//                    (input layouts).
//   <p>.advantages   next_values [E,N] (V of the observation after the last stored step) ->
//                    ready i32 [1]; writes rollout: the bootstrap value at truncation (or the
//                    last value when not truncated), GAE, advantage normalisation; reads critic.
//   <p>.update_actor ready -> stats (metrics); writes actor, reads rollout: folds the rollout's
//                    inputs into the input normaliser, PPO epochs (minibatches from
//                    (seed, "rl.minibatch", episode, epoch)), commits the statistics.
//   <p>.update_critic ready -> stats (metrics); writes critic, reads rollout; the same.
#pragma once

#include <string>

#include "graph/registry.h"
#include "operators/ppo/config.h"

namespace mf::ppo_plugin {

Status register_ppo_plugin(Registry& registry, const PluginOwner* owner, const std::string& prefix,
                           ppo::CriticKind kind);

}  // namespace mf::ppo_plugin
