mf_add_test(mf_metrics_tests
  SOURCES episode_metrics_test.cc statistics_test.cc results_table_test.cc
  LIBS mf_metrics)
# Against the real environment.
mf_add_test(mf_metrics_env_tests
  SOURCES episode_metrics_env_test.cc
  LIBS mf_metrics mf_env)
