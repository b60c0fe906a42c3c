# Neural networks: MLP 18-64-64-5 forward+backward+Adam at 192 and 1,200 rows, forward-only at 96.
mf_add_bench(nn_bench SOURCES ${CMAKE_CURRENT_LIST_DIR}/nn_bench.cc
  ${CMAKE_CURRENT_LIST_DIR}/nn_workload.cc LIBS mf_nn)
