# mf_graph_testing: the harness every test suite uses (OperatorHarness, pipeline helpers,
# testing.* operators). matchers.h is header only and needs GTest.
add_library(mf_graph_testing STATIC harness.cc testing_ops.cc thread_collective.cc)
target_link_libraries(mf_graph_testing PUBLIC mf_graph mf_core_ops)
target_compile_options(mf_graph_testing PRIVATE ${MF_GCC12_STRING_WORKAROUND})
