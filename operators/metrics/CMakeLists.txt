# Episode metrics, aggregation over episodes and seeds, results tables (no dependency on graph/).
add_library(mf_metrics
  episode_metrics.cc
  statistics.cc
  results_table.cc)
target_include_directories(mf_metrics PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}> $<INSTALL_INTERFACE:include/marlflow>)
add_library(marlflow::metrics ALIAS mf_metrics)
