# Tests of the plugin kit (plugins/kit).
mf_add_test(plugin_kit_test SOURCES plugin_kit_test.cc LIBS mf_plugin_kit mf_graph_testing)
# Data-parallel training with ranks as threads (issue 15): R ranks of mappo_smoke / ippo_smoke
# give the bits of one process; here, not in tests/tools, so that the tsan preset runs it too.
if(TARGET mf_train)
  mf_add_test(data_parallel_test SOURCES data_parallel_test.cc
    ${PROJECT_SOURCE_DIR}/tests/pipelines/pipeline_env.cc
    LIBS mf_graph mf_core_ops mf_env_ops mf_curriculum_ops mf_metrics_ops mf_policy_ops mf_train
      mf_graph_testing)
  add_dependencies(data_parallel_test mf_plugin_mappo mf_plugin_ippo)
  target_compile_definitions(data_parallel_test PRIVATE
    MF_ALGO_PLUGIN_DIR="${PROJECT_BINARY_DIR}/plugins")
  target_compile_options(data_parallel_test PRIVATE ${MF_GCC12_STRING_WORKAROUND})
endif()
