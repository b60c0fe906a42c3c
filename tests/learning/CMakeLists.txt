# Seeded learning tests through the graph: shipped pipelines trained by mf_train's TrainSession
# and evaluated by its Evaluator (learn.h; needs the algorithm plugins of the build tree).
if(TARGET mf_train)
  foreach(algo ppo qmix gacrl)
    set(t ${algo}_learning_test)
    mf_add_test(${t} SOURCES ${t}.cc learn.cc
      ${PROJECT_SOURCE_DIR}/tests/pipelines/pipeline_env.cc
      LIBS mf_graph mf_core_ops mf_env_ops mf_curriculum_ops mf_metrics_ops mf_policy_ops mf_train
      LABELS learning)
    target_compile_definitions(${t} PRIVATE MF_ALGO_PLUGIN_DIR="${PROJECT_BINARY_DIR}/plugins")
    target_compile_options(${t} PRIVATE ${MF_GCC12_STRING_WORKAROUND})
  endforeach()
  add_dependencies(ppo_learning_test mf_plugin_mappo mf_plugin_ippo)
  add_dependencies(qmix_learning_test mf_plugin_qmix)
  add_dependencies(gacrl_learning_test mf_plugin_gacrl)
endif()
