# The benchmark workloads of bench/ (compiled in directly, as marlflow and the bench binaries do).
mf_add_test(bench_workload_test SOURCES workload_test.cc ${PROJECT_SOURCE_DIR}/bench/env_workload.cc
  LIBS mf_env TBB::tbb)
