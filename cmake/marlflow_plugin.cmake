# mf_add_plugin(<name> SOURCES ... [LIBS ...] [OUTPUT_DIR <dir>] [INSTALL])
#
# Builds plugin <name> as a MODULE library target mf_plugin_<name>, file libmf_plugin_<name>.so,
# into ${CMAKE_BINARY_DIR}/plugins (or OUTPUT_DIR), linked against the marlflow core. Symbols are
# hidden except the MF_PLUGIN entry; static libraries linked in stay private to the plugin.
# INSTALL installs it to <libdir>/marlflow/plugins, where the loader of an installed core looks.
# Works in the marlflow tree (links mf_graph) and out of tree after find_package(marlflow)
# (links marlflow::graph).
include_guard(GLOBAL)
include(GNUInstallDirs)

function(mf_add_plugin name)
  cmake_parse_arguments(ARG "INSTALL" "OUTPUT_DIR" "SOURCES;LIBS" ${ARGN})
  if(NOT ARG_SOURCES)
    message(FATAL_ERROR "mf_add_plugin(${name}): SOURCES is required")
  endif()
  if(NOT name MATCHES "^[a-z][a-z0-9_]*$")
    message(FATAL_ERROR "mf_add_plugin(${name}): the name must be lower_snake")
  endif()
  if(NOT ARG_OUTPUT_DIR)
    set(ARG_OUTPUT_DIR "${CMAKE_BINARY_DIR}/plugins")
  endif()
  if(TARGET mf_graph)
    set(core mf_graph)
  else()
    set(core marlflow::graph)
  endif()
  set(target mf_plugin_${name})
  add_library(${target} MODULE ${ARG_SOURCES})
  target_link_libraries(${target} PRIVATE ${core} ${ARG_LIBS})
  set_target_properties(${target} PROPERTIES
    PREFIX "lib"
    OUTPUT_NAME "mf_plugin_${name}"
    SUFFIX ".so"
    LIBRARY_OUTPUT_DIRECTORY "${ARG_OUTPUT_DIR}"
    CXX_VISIBILITY_PRESET hidden
    VISIBILITY_INLINES_HIDDEN ON)
  # Only the entry is exported (also template instantiations of the standard library stay local).
  set(map_file "${CMAKE_BINARY_DIR}/mf_plugin_exports.map")
  if(NOT EXISTS "${map_file}")
    file(WRITE "${map_file}" "{\n  global: mf_plugin_descriptor;\n  local: *;\n};\n")
  endif()
  target_link_options(${target} PRIVATE "LINKER:--exclude-libs,ALL"
    "LINKER:--version-script=${map_file}")
  set_property(TARGET ${target} APPEND PROPERTY LINK_DEPENDS "${map_file}")
  if(ARG_INSTALL)
    install(TARGETS ${target} LIBRARY DESTINATION "${CMAKE_INSTALL_LIBDIR}/marlflow/plugins")
  endif()
endfunction()
