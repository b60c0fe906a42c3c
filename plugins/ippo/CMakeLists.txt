mf_add_plugin(ippo SOURCES ippo_plugin.cc LIBS mf_ppo_plugin_common)
target_compile_options(mf_plugin_ippo PRIVATE ${MF_GCC12_STRING_WORKAROUND})
