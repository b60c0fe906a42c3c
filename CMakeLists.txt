# marlflow: a C++20 dataflow framework for cooperative multi-agent RL.
cmake_minimum_required(VERSION 3.25)
project(marlflow VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(MF_WERROR "Treat compiler warnings as errors (CI turns this on)" OFF)
option(MF_BUILD_TESTS "Build the GoogleTest suite" ON)
option(MF_BUILD_BENCH "Build the Google Benchmark binaries" ON)
option(MF_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
set(MF_ARCH "native" CACHE STRING "Value for -march (native, or x86-64-v3 for a portable build)")

# Bit-exact environment parity needs IEEE arithmetic without contracted multiply-adds;
# Eigen's kernels still use FMA instructions explicitly. Never -ffast-math.
add_compile_options(-march=${MF_ARCH} -ffp-contract=off -fno-fast-math)
add_compile_options(-Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wno-unused-parameter)
if(MF_WERROR)
  add_compile_options(-Werror)
endif()
if(MF_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(TBB REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)

if(MF_BUILD_TESTS)
  find_package(GTest REQUIRED)
  include(GoogleTest)
  enable_testing()
endif()
if(MF_BUILD_BENCH)
  find_package(benchmark REQUIRED)
endif()

include(cmake/marlflow_helpers.cmake)

# Build-tree plugin search path, compiled into the core so that plugins built here are found.
set(MF_PLUGIN_BUILD_DIR "${CMAKE_BINARY_DIR}/plugins")

# Each part is added when it exists, so the tree stays buildable while it grows.
foreach(part base graph operators plugins tools tests bench examples)
  if(part STREQUAL "tests" AND NOT MF_BUILD_TESTS)
    continue()
  endif()
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${part}/CMakeLists.txt")
    add_subdirectory(${part})
  endif()
endforeach()
