mf_add_plugin(mappo SOURCES mappo_plugin.cc LIBS mf_ppo_plugin_common)
target_compile_options(mf_plugin_mappo PRIVATE ${MF_GCC12_STRING_WORKAROUND})
