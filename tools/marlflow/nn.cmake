# `marlflow bench nn` (cmd_bench_nn.cc).
target_link_libraries(marlflow PRIVATE mf_nn)
