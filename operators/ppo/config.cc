#include "operators/ppo/config.h"

namespace mf::ppo {

std::string PpoConfig::check() const {
  if (actor_net.hidden < 1 || actor_net.layers < 0) return "actor_net: hidden >= 1, layers >= 0";
  if (critic_net.hidden < 1 || critic_net.layers < 0) return "critic_net: hidden >= 1, layers >= 0";
  if (actor_entities) {
    if (std::string e = actor_entities->check(); !e.empty()) return "actor: " + e;
    if (feature_norm || normalize_inputs)
      return "actor: feature_norm and normalize_inputs read a flat input, not an entity encoder";
  }
  if (!(lr_actor >= 0) || !(lr_critic >= 0)) return "lr_actor / lr_critic must be >= 0";
  if (!(adam_eps > 0)) return "adam_eps must be > 0";
  if (!(clip > 0)) return "clip must be > 0";
  if (use_value_clip && !(value_clip > 0)) return "value_clip must be > 0";
  if (!(huber_delta > 0)) return "huber_delta must be > 0";
  if (!(entropy_coef >= 0)) return "entropy_coef must be >= 0";
  if (!(value_coef > 0)) return "value_coef must be > 0";
  if (epochs < 1) return "epochs must be >= 1";
  if (minibatches < 1) return "minibatches must be >= 1";
  if (update_blocks < 1) return "update_blocks must be >= 1";
  if (!(gamma >= 0 && gamma <= 1)) return "gamma must be in [0, 1]";
  if (!(gae_lambda >= 0 && gae_lambda <= 1)) return "gae_lambda must be in [0, 1]";
  return "";
}

}  // namespace mf::ppo
