# Executor overhead: the 10-node graph of trivial operators, serial and TBB at 1 and 2 threads.
mf_add_bench(executor_bench SOURCES ${CMAKE_CURRENT_LIST_DIR}/executor_bench.cc
  ${CMAKE_CURRENT_LIST_DIR}/executor_workload.cc LIBS mf_graph mf_core_ops)
target_compile_options(executor_bench PRIVATE ${MF_GCC12_STRING_WORKAROUND})
