# cmake -DBUILD_DIR=<marlflow build> -DSOURCE_DIR=<repo> -DWORK_DIR=<scratch> -DCHECK=<exe>
#   -DCXX_COMPILER=<the build's C++ compiler> -P ...
# Installs the marlflow SDK from BUILD_DIR into a scratch prefix, builds examples/plugin out of
# tree against it with find_package(marlflow), installs the plugin there, and runs CHECK, which
# loads the plugin with the PluginLoader (by file and by name from the installed plugin dir).
foreach(v BUILD_DIR SOURCE_DIR WORK_DIR CHECK CXX_COMPILER)
  if(NOT DEFINED ${v})
    message(FATAL_ERROR "plugin_install_test: ${v} is not set")
  endif()
endforeach()
file(REMOVE_RECURSE "${WORK_DIR}")
set(prefix "${WORK_DIR}/prefix")

function(run what)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "plugin_install_test: ${what} failed (${rc}):\n${out}\n${err}")
  endif()
endfunction()

run("installing marlflow" ${CMAKE_COMMAND} --install "${BUILD_DIR}" --prefix "${prefix}"
  --component marlflow_sdk)
foreach(f lib/cmake/marlflow/marlflowConfig.cmake lib/cmake/marlflow/marlflowConfigVersion.cmake
    lib/cmake/marlflow/marlflow_plugin.cmake include/marlflow/graph/plugin_api.h
    include/marlflow/graph/registry.h include/marlflow/base/counter_rng.h)
  if(NOT EXISTS "${prefix}/${f}")
    message(FATAL_ERROR "plugin_install_test: ${f} was not installed")
  endif()
endforeach()
# The host's compiler: the loader refuses a plugin built by another toolchain (the debug preset
# builds marlflow with Clang).
run("configuring examples/plugin" ${CMAKE_COMMAND} -S "${SOURCE_DIR}/examples/plugin"
  -B "${WORK_DIR}/build" -G Ninja -DCMAKE_BUILD_TYPE=Release "-DCMAKE_PREFIX_PATH=${prefix}"
  "-DCMAKE_CXX_COMPILER=${CXX_COMPILER}"
  "-DCMAKE_CXX_FLAGS=-Wall -Wextra -Wpedantic -Werror")
run("building examples/plugin" ${CMAKE_COMMAND} --build "${WORK_DIR}/build")
run("installing examples/plugin" ${CMAKE_COMMAND} --install "${WORK_DIR}/build" --prefix "${prefix}")
set(plugin "${WORK_DIR}/build/plugins/libmf_plugin_example.so")
if(NOT EXISTS "${plugin}")
  message(FATAL_ERROR "plugin_install_test: ${plugin} was not built")
endif()
run("loading the example plugin" ${CMAKE_COMMAND} -E env "MF_EXAMPLE_PLUGIN=${plugin}"
  "MARLFLOW_PLUGIN_PATH=${prefix}/lib/marlflow/plugins" "${CHECK}")
file(REMOVE_RECURSE "${WORK_DIR}")
