# `marlflow env check` (cmd_env.cc) and `marlflow bench env` (cmd_bench_env.cc).
target_link_libraries(marlflow PRIVATE mf_env mf_env_bench)
