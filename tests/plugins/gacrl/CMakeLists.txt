# The GACRL plugin through the graph (pipelines/gacrl_smoke.json): threads, resume, swaps, evaluation.
if(TARGET mf_train)
  mf_add_test(gacrl_pipeline_test SOURCES gacrl_pipeline_test.cc
    ${PROJECT_SOURCE_DIR}/tests/pipelines/pipeline_env.cc
    LIBS mf_graph mf_core_ops mf_env_ops mf_curriculum_ops mf_metrics_ops mf_policy_ops mf_train)
  add_dependencies(gacrl_pipeline_test mf_plugin_gacrl mf_plugin_mappo)
  target_compile_definitions(gacrl_pipeline_test PRIVATE
    MF_ALGO_PLUGIN_DIR="${PROJECT_BINARY_DIR}/plugins")
  target_compile_options(gacrl_pipeline_test PRIVATE ${MF_GCC12_STRING_WORKAROUND})
endif()
