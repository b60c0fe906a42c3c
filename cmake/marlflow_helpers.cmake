# The environment of every test: under the sanitizers (MF_SANITIZE), UBSan's suppressions of
# third-party code (tools/sanitizers/ubsan.supp, each entry with its reason) and stack traces.
set(MF_TEST_ENVIRONMENT "")
if(MF_SANITIZE)
  set(MF_TEST_ENVIRONMENT
    "UBSAN_OPTIONS=suppressions=${PROJECT_SOURCE_DIR}/tools/sanitizers/ubsan.supp:print_stacktrace=1")
endif()

# mf_add_test(NAME SOURCES ... LIBS ...): one GoogleTest binary, its tests discovered by CTest.
# Tests run from the source root so that they can read pipelines/ and ../shared/.
function(mf_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    MF_SOURCE_DIR="${PROJECT_SOURCE_DIR}" MF_BINARY_DIR="${PROJECT_BINARY_DIR}")
  set(properties "")
  if(MF_TEST_ENVIRONMENT)
    set(properties PROPERTIES ENVIRONMENT "${MF_TEST_ENVIRONMENT}")
  endif()
  gtest_discover_tests(${name} WORKING_DIRECTORY "${PROJECT_SOURCE_DIR}"
    DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 60 ${properties})
endfunction()

# mf_add_bench(NAME SOURCES ... LIBS ...): one Google Benchmark binary in bench/.
function(mf_add_bench name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} benchmark::benchmark benchmark::benchmark_main)
endfunction()

# mf_add_plugin(NAME SOURCES ... LIBS ... [OUTPUT_DIR dir] [INSTALL]): a plugin MODULE library
# (defined in marlflow_plugin.cmake, which is also installed for out-of-tree plugins).
include("${CMAKE_CURRENT_LIST_DIR}/marlflow_plugin.cmake")
