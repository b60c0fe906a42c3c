# Seeded learning tests through the graph: shipped pipelines trained by mf_train's TrainSession
# and evaluated by its Evaluator (needs the mappo / ippo plugins of the build tree).
if(TARGET mf_train)
  mf_add_test(ppo_learning_test SOURCES ppo_learning_test.cc
    ${PROJECT_SOURCE_DIR}/tests/pipelines/pipeline_env.cc
    LIBS mf_graph mf_core_ops mf_env_ops mf_curriculum_ops mf_metrics_ops mf_policy_ops mf_train)
  add_dependencies(ppo_learning_test mf_plugin_mappo mf_plugin_ippo)
  target_compile_definitions(ppo_learning_test PRIVATE
    MF_ALGO_PLUGIN_DIR="${PROJECT_BINARY_DIR}/plugins")
  target_compile_options(ppo_learning_test PRIVATE ${MF_GCC12_STRING_WORKAROUND})
endif()
