mf_add_test(mf_metrics_tests
  SOURCES episode_metrics_test.cc statistics_test.cc results_table_test.cc
  LIBS mf_metrics)
