# Graph wrappers of the shared PPO library on the plugin kit, by plugin prefix and critic kind.
add_library(mf_ppo_plugin_common STATIC ppo_plugin.cc)
target_link_libraries(mf_ppo_plugin_common PUBLIC mf_graph mf_ppo mf_plugin_kit)
target_compile_options(mf_ppo_plugin_common PRIVATE ${MF_GCC12_STRING_WORKAROUND})
set_target_properties(mf_ppo_plugin_common PROPERTIES POSITION_INDEPENDENT_CODE ON
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
