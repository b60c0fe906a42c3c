# The environment of every test: under the sanitizers (MF_SANITIZE, MF_TSAN), their suppressions
# of third-party code (tools/sanitizers/*.supp, each entry with its reason) and stack traces. Under
# TSan allocator_may_return_null=1, as the debug preset sets for ASan: tests ask for exbibytes on
# purpose, to check that a failed allocation is an error, and the runtime would stop the process.
set(MF_TEST_ENVIRONMENT "")
if(MF_SANITIZE)
  set(MF_TEST_ENVIRONMENT
    "UBSAN_OPTIONS=suppressions=${PROJECT_SOURCE_DIR}/tools/sanitizers/ubsan.supp:print_stacktrace=1")
elseif(MF_TSAN)
  set(MF_TEST_ENVIRONMENT
    "TSAN_OPTIONS=suppressions=${PROJECT_SOURCE_DIR}/tools/sanitizers/tsan.supp:halt_on_error=1:second_deadlock_stack=1:allocator_may_return_null=1")
endif()

# mf_add_test(NAME SOURCES ... LIBS ... [LABELS ...]): one GoogleTest binary, its tests
# discovered by CTest (with the labels given: `learning` marks the long seeded learning runs, which
# the sanitizer presets leave out). Tests run from the source root so that they can read
# pipelines/ and ../shared/.
function(mf_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  set_property(GLOBAL APPEND PROPERTY MF_TEST_TARGETS ${name})  # for tests/: mf_test_binaries
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    MF_SOURCE_DIR="${PROJECT_SOURCE_DIR}" MF_BINARY_DIR="${PROJECT_BINARY_DIR}")
  set(properties "")
  if(MF_TEST_ENVIRONMENT OR ARG_LABELS)
    set(properties PROPERTIES)
  endif()
  if(MF_TEST_ENVIRONMENT)
    list(APPEND properties ENVIRONMENT "${MF_TEST_ENVIRONMENT}")
  endif()
  if(ARG_LABELS)
    list(APPEND properties LABELS "${ARG_LABELS}")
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
