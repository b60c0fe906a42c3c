# simple_spread_v3 throughput: single-thread step+observe kernels and the TBB multi-thread loop.
mf_add_bench(env_bench SOURCES ${CMAKE_CURRENT_LIST_DIR}/env_bench.cc
  ${CMAKE_CURRENT_LIST_DIR}/env_workload.cc LIBS mf_env TBB::tbb)
set_source_files_properties(${CMAKE_CURRENT_LIST_DIR}/env_workload.cc TARGET_DIRECTORY env_bench
  PROPERTIES COMPILE_OPTIONS -fno-math-errno)
