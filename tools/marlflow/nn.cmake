# `marlflow bench nn` (cmd_bench_nn.cc; its workload is bench/nn_workload.cc, compiled in here).
target_link_libraries(marlflow PRIVATE mf_nn)
target_sources(marlflow PRIVATE ${PROJECT_SOURCE_DIR}/bench/nn_workload.cc)
