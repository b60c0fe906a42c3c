# The QMIX plugin through the graph (pipelines/qmix_smoke.json): threads, resume, swaps, evaluation.
if(TARGET mf_train)
  mf_add_test(qmix_pipeline_test SOURCES qmix_pipeline_test.cc
    ${PROJECT_SOURCE_DIR}/tests/pipelines/pipeline_env.cc
    LIBS mf_graph mf_core_ops mf_env_ops mf_curriculum_ops mf_metrics_ops mf_policy_ops mf_train)
  add_dependencies(qmix_pipeline_test mf_plugin_qmix mf_plugin_mappo)
  target_compile_definitions(qmix_pipeline_test PRIVATE
    MF_ALGO_PLUGIN_DIR="${PROJECT_BINARY_DIR}/plugins")
  target_compile_options(qmix_pipeline_test PRIVATE ${MF_GCC12_STRING_WORKAROUND})
endif()
