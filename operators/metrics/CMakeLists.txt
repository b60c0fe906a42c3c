# Episode metrics, aggregation over episodes and seeds, results tables (no dependency on graph/).
add_library(mf_metrics
  episode_metrics.cc
  statistics.cc
  results_table.cc)
target_include_directories(mf_metrics PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}> $<INSTALL_INTERFACE:include/marlflow>)
target_link_libraries(mf_metrics PUBLIC mf_base)
add_library(marlflow::metrics ALIAS mf_metrics)

# Graph wrappers (metrics.episode_log, metrics.accumulate) and the reporter summary table.
add_library(mf_metrics_ops STATIC metrics_ops.cc)
target_link_libraries(mf_metrics_ops PUBLIC mf_graph mf_metrics)
target_compile_options(mf_metrics_ops PRIVATE ${MF_GCC12_STRING_WORKAROUND})
