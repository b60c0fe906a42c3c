# `marlflow bench executor` (cmd_bench_executor.cc; its pipeline is bench/executor_workload.cc,
# compiled in here).
target_sources(marlflow PRIVATE ${PROJECT_SOURCE_DIR}/bench/executor_workload.cc)
