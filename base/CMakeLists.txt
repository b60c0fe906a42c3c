# mf_base: the ground floor under graph/ and operators/ — Status/Result, Tensor/Shape, StateDict
# and the counter-based random streams. SHARED, like mf_graph: the host, mf_graph and every plugin
# (through mf_nn and friends) then use one copy of each symbol at run time.
add_library(mf_base SHARED tensor.cc state_dict.cc schedule.cc json_read.cc portable_math.cc)
target_include_directories(mf_base PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}> $<INSTALL_INTERFACE:include/marlflow>)
target_link_libraries(mf_base PUBLIC nlohmann_json::nlohmann_json)
target_compile_features(mf_base PUBLIC cxx_std_20)
set_target_properties(mf_base PROPERTIES OUTPUT_NAME marlflow_base EXPORT_NAME base)
add_library(marlflow::base ALIAS mf_base)

# Part of the SDK that out-of-tree plugins build against (see graph/plugin_loader.cmake).
include(GNUInstallDirs)
install(TARGETS mf_base EXPORT marlflowTargets COMPONENT marlflow_sdk
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
  INCLUDES DESTINATION include/marlflow)
install(DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}/" DESTINATION include/marlflow/base
  COMPONENT marlflow_sdk FILES_MATCHING PATTERN "*.h")
