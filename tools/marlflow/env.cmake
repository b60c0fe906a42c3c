# `marlflow env check` (cmd_env.cc) and `marlflow bench env` (cmd_bench_env.cc; its workload is
# bench/env_workload.cc, compiled in here rather than linked from a library).
target_link_libraries(marlflow PRIVATE mf_env TBB::tbb)
target_sources(marlflow PRIVATE ${PROJECT_SOURCE_DIR}/bench/env_workload.cc)
# As in mf_env: sqrt without errno bookkeeping lets the action loop vectorise.
set_source_files_properties(${PROJECT_SOURCE_DIR}/bench/env_workload.cc TARGET_DIRECTORY marlflow
  PROPERTIES COMPILE_OPTIONS -fno-math-errno)
