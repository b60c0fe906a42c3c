# An out-of-tree marlflow plugin, built against an installed marlflow:
#   cmake -S examples/plugin -B build/example -DCMAKE_PREFIX_PATH=<marlflow prefix>
#   cmake --build build/example
# The result, build/example/plugins/libmf_plugin_example.so, loads with
#   MARLFLOW_PLUGIN_PATH=build/example/plugins and "plugins": ["example"] in a pipeline.
cmake_minimum_required(VERSION 3.25)
project(marlflow_example_plugin LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)

find_package(marlflow REQUIRED)

# Target mf_plugin_example, file plugins/libmf_plugin_example.so; INSTALL puts it into
# <prefix>/lib/marlflow/plugins, where an installed marlflow looks.
mf_add_plugin(example SOURCES epsilon_greedy.cc INSTALL)
