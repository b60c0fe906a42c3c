// The IPPO plugin: the shared PPO wrappers with an independent critic (own observation).
#include "graph/plugin_api.h"
#include "plugins/ppo_common/ppo_plugin.h"

namespace {

mf::Status register_ippo(mf::Registry& registry, const mf::PluginOwner* owner) {
  return mf::ppo_plugin::register_ppo_plugin(registry, owner, "ippo",
                                             mf::ppo::CriticKind::kIndependent);
}

}  // namespace

MF_PLUGIN("ippo", "1.0.0", register_ippo)
