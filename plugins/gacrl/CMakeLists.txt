mf_add_plugin(gacrl SOURCES gacrl_plugin.cc LIBS mf_gacrl mf_rl mf_plugin_kit TBB::tbb)
target_compile_options(mf_plugin_gacrl PRIVATE ${MF_GCC12_STRING_WORKAROUND})
