# mf_graph: the framework core (values, contracts, registry, pipeline, validation, executors).
# SHARED so that the host and every plugin share one registry.
add_library(mf_graph SHARED
  value.cc
  contract.cc
  contract_builder.cc
  operator.cc
  resource.cc
  resource_deps.cc
  validate_resources.cc
  env_shape.cc
  registry.cc
  diagnostic.cc
  json_util.cc
  pipeline.cc
  pipeline_extends.cc
  validate/context.cc
  validate/top_level.cc
  validate/plugins.cc
  validate/nodes.cc
  validate/edges.cc
  validate/races.cc
  validate/evaluation.cc
  validate/memory.cc
  schema.cc
  trace.cc
  executor.cc
  runtime.cc
)
target_include_directories(mf_graph PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/..> $<INSTALL_INTERFACE:include/marlflow>)
target_link_libraries(mf_graph PUBLIC mf_base TBB::tbb nlohmann_json::nlohmann_json Threads::Threads)
target_compile_features(mf_graph PUBLIC cxx_std_20)
# GCC 12 reports false -Wrestrict positives inside std::string at -O3 (GCC PR105329).
set(MF_GCC12_STRING_WORKAROUND $<$<AND:$<CXX_COMPILER_ID:GNU>,$<VERSION_LESS:$<CXX_COMPILER_VERSION>,13>>:-Wno-restrict>)
target_compile_options(mf_graph PRIVATE ${MF_GCC12_STRING_WORKAROUND})
set(MF_GCC12_STRING_WORKAROUND ${MF_GCC12_STRING_WORKAROUND} PARENT_SCOPE)
set_target_properties(mf_graph PROPERTIES OUTPUT_NAME marlflow_graph)
add_library(marlflow::graph ALIAS mf_graph)

# The plugin loader (graph/plugin*) is written separately; it adds itself here when present.
if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/plugin_loader.cmake")
  include("${CMAKE_CURRENT_SOURCE_DIR}/plugin_loader.cmake")
endif()

# ---- install -------------------------------------------------------------------------------
include(GNUInstallDirs)
install(TARGETS mf_graph EXPORT marlflowTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
  INCLUDES DESTINATION include/marlflow)
install(DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}/"
  DESTINATION include/marlflow/graph
  FILES_MATCHING PATTERN "*.h")

# ---- core test/demo operators ----------------------------------------------------------------
add_library(mf_core_ops STATIC core/core_ops.cc)
target_link_libraries(mf_core_ops PUBLIC mf_graph)
target_compile_options(mf_core_ops PRIVATE ${MF_GCC12_STRING_WORKAROUND})

# ---- test harness used by every test suite -------------------------------------------------
if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/testing/CMakeLists.txt")
  add_subdirectory(testing)
endif()
