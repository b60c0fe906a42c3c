# Executor overhead: the 10-node graph of trivial operators, serial and TBB at 1 and 2 threads.
if(TARGET mf_graph_testing)
  mf_add_bench(executor_bench SOURCES ${CMAKE_CURRENT_LIST_DIR}/executor_bench.cc
    LIBS mf_graph_testing)
endif()
