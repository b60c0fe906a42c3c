# Install rules for out-of-tree plugins: the core headers and libraries (installed by
# base/CMakeLists.txt and graph/CMakeLists.txt), the exported targets marlflow::base and
# marlflow::graph and the package config. Included by graph/plugin_loader.cmake.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(MF_INSTALL_CMAKEDIR "${CMAKE_INSTALL_LIBDIR}/cmake/marlflow")
file(STRINGS "${PROJECT_SOURCE_DIR}/graph/plugin_api.h" _mf_abi_major REGEX "#define MF_PLUGIN_ABI_MAJOR")
file(STRINGS "${PROJECT_SOURCE_DIR}/graph/plugin_api.h" _mf_abi_minor REGEX "#define MF_PLUGIN_ABI_MINOR")
string(REGEX REPLACE ".* ([0-9]+)$" "\\1" MF_PLUGIN_ABI_MAJOR "${_mf_abi_major}")
string(REGEX REPLACE ".* ([0-9]+)$" "\\1" MF_PLUGIN_ABI_MINOR "${_mf_abi_minor}")

install(EXPORT marlflowTargets NAMESPACE marlflow:: DESTINATION "${MF_INSTALL_CMAKEDIR}")
configure_package_config_file("${PROJECT_SOURCE_DIR}/cmake/marlflowConfig.cmake.in"
  "${PROJECT_BINARY_DIR}/cmake/marlflowConfig.cmake"
  INSTALL_DESTINATION "${MF_INSTALL_CMAKEDIR}")
write_basic_package_version_file("${PROJECT_BINARY_DIR}/cmake/marlflowConfigVersion.cmake"
  VERSION "${PROJECT_VERSION}" COMPATIBILITY ExactVersion)
install(FILES
  "${PROJECT_BINARY_DIR}/cmake/marlflowConfig.cmake"
  "${PROJECT_BINARY_DIR}/cmake/marlflowConfigVersion.cmake"
  "${PROJECT_SOURCE_DIR}/cmake/marlflow_plugin.cmake"
  DESTINATION "${MF_INSTALL_CMAKEDIR}")
