# The plugin kit: env-shape access, network resources, block workspaces, sharded gradients and
# the on-policy rollout / advantages, the observation as entities, a static library compiled into each algorithm plugin.
add_library(mf_plugin_kit STATIC kit.cc on_policy.cc)
target_link_libraries(mf_plugin_kit PUBLIC mf_graph mf_nn mf_rl mf_gacrl)
target_compile_options(mf_plugin_kit PRIVATE ${MF_GCC12_STRING_WORKAROUND})
set_target_properties(mf_plugin_kit PROPERTIES POSITION_INDEPENDENT_CODE ON
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
