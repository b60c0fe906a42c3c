// Graph wrappers of the shared PPO library (operators/ppo) on the plugin kit (plugins/kit),
// registered under a plugin prefix. MAPPO and IPPO call register_ppo_plugin with their prefix
// and critic kind; everything else is this one copy, so the actor contracts are identical across
// the two plugins and an IPPO -> MAPPO swap keeps the actor (the critic is rebuilt).
//
// Resources: <p>.actor (PpoActor + Adam) and <p>.critic (PpoCritic, centralised for mappo,
// independent for ippo, + Adam + ValueNorm, provides mf.value_norm; state string "critic_kind":
// another kind's state keeps the fresh critic and logs "critic rebuilt") are kit network
// resources (kit::NetworkOf: env dependency, common params, state key gradient_steps);
// <p>.rollout is the kit's.
// Operators (E, N bound from the connected inputs; obs width checked against the env; act and
// value shard their rows on kit::AgentRows):
//   <p>.act            obs -> actions, log_probs; stream (seed, "ppo.act", episode, step)
//   <p>.value          obs -> values (critic scale)
//   <p>.store          obs, actions, log_probs, values, reward, truncated -> stored
//   <p>.advantages     the kit's: next_values -> ready (bootstrap, GAE, normalisation)
//   <p>.update_actor   ready -> stats; epochs x minibatches (seed, "rl.minibatch", episode, epoch)
//   <p>.update_critic  ready -> stats; the same for the critic
// `marlflow ops <p>` lists every port, parameter and doc.
#pragma once

#include <string>

#include "graph/registry.h"
#include "operators/ppo/config.h"

namespace mf::ppo_plugin {

Status register_ppo_plugin(Registry& registry, const PluginOwner* owner, const std::string& prefix,
                           ppo::CriticKind kind);

}  // namespace mf::ppo_plugin
