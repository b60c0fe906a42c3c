# Tests of the operator wrappers (env, curriculum, metrics, policy) and of the shipped
# reference pipelines (pipelines/random.json, pipelines/oracle.json).
set(mf_ops_test_libs mf_env_ops mf_curriculum_ops mf_metrics_ops mf_policy_ops mf_graph_testing)
mf_add_test(env_ops_operator_test SOURCES operator_test.cc LIBS ${mf_ops_test_libs})
mf_add_test(env_ops_pipeline_test SOURCES pipeline_test.cc LIBS ${mf_ops_test_libs})
mf_add_test(env_ops_no_alloc_test SOURCES no_alloc_test.cc LIBS ${mf_ops_test_libs})
mf_add_test(env_ops_shape_test SOURCES env_shape_test.cc LIBS ${mf_ops_test_libs})
