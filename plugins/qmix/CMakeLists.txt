mf_add_plugin(qmix SOURCES qmix_plugin.cc LIBS mf_qmix mf_rl mf_plugin_kit TBB::tbb)
target_compile_options(mf_plugin_qmix PRIVATE ${MF_GCC12_STRING_WORKAROUND})
