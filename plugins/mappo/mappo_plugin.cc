// The MAPPO plugin: the shared PPO wrappers with a centralised critic (env state + agent id).
#include "graph/plugin_api.h"
#include "plugins/ppo_common/ppo_plugin.h"

namespace {

mf::Status register_mappo(mf::Registry& registry, const mf::PluginOwner* owner) {
  return mf::ppo_plugin::register_ppo_plugin(registry, owner, "mappo",
                                             mf::ppo::CriticKind::kCentralised);
}

}  // namespace

MF_PLUGIN("mappo", "1.0.0", register_mappo)
