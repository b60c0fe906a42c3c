# The plugin boundary (graph/plugin_*), compiled into mf_graph, and the install/find_package
# machinery. Included by graph/CMakeLists.txt.
target_sources(mf_graph PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/plugin_loader.cc
  ${CMAKE_CURRENT_LIST_DIR}/plugin_swap.cc)
target_compile_definitions(mf_graph PRIVATE MF_PLUGIN_BUILD_DIR="${MF_PLUGIN_BUILD_DIR}")
target_link_libraries(mf_graph PUBLIC ${CMAKE_DL_LIBS})
# Exported as marlflow::graph.
set_target_properties(mf_graph PROPERTIES EXPORT_NAME graph)
# Everything graph/ installs (the library, its headers, the package files) is the SDK that
# out-of-tree plugins build against: `cmake --install <build> --component marlflow_sdk`.
set(CMAKE_INSTALL_DEFAULT_COMPONENT_NAME marlflow_sdk)
include("${PROJECT_SOURCE_DIR}/cmake/marlflow_package.cmake")
