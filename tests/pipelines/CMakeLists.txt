# Shipped pipelines: validation of every file, MAPPO / IPPO smoke runs (thread-count
# independence) and an IPPO -> MAPPO swap. Learning through the graph is tests/learning.
set(mf_pipeline_test_libs mf_graph mf_core_ops mf_env_ops mf_curriculum_ops mf_metrics_ops
  mf_policy_ops mf_train mf_nn)  # mf_train: the evaluation pipeline check of load_shipped;
# mf_nn: the SIMD target switch (operators/nn/simd.h)
mf_add_test(pipelines_test SOURCES pipelines_test.cc pipeline_env.cc LIBS ${mf_pipeline_test_libs})
mf_add_test(ppo_pipeline_test SOURCES ppo_pipeline_test.cc pipeline_env.cc
  LIBS ${mf_pipeline_test_libs})
foreach(t pipelines_test ppo_pipeline_test)
  add_dependencies(${t} mf_plugin_mappo mf_plugin_ippo)
  target_compile_definitions(${t} PRIVATE MF_ALGO_PLUGIN_DIR="${PROJECT_BINARY_DIR}/plugins")
  target_compile_options(${t} PRIVATE ${MF_GCC12_STRING_WORKAROUND})
endforeach()

# The evaluation protocol (tools/train/evaluator.h) and `marlflow bench train --json`.
if(TARGET mf_train)
  mf_add_test(eval_test SOURCES eval_test.cc pipeline_env.cc LIBS ${mf_pipeline_test_libs})
  add_dependencies(eval_test mf_plugin_mappo mf_plugin_ippo)
  if(TARGET marlflow)
    add_dependencies(eval_test marlflow)
  endif()
  target_compile_definitions(eval_test PRIVATE MF_ALGO_PLUGIN_DIR="${PROJECT_BINARY_DIR}/plugins")
  target_compile_options(eval_test PRIVATE ${MF_GCC12_STRING_WORKAROUND})
endif()
