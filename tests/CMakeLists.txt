# Tests mirror the source tree; each folder is added when it exists. Under ThreadSanitizer
# (MF_TSAN, the tsan preset) only the executor, plugin and graph tests: they are where threads
# meet (the flow graph, sharded updates, swaps while a process runs).
set(mf_test_parts base graph operators plugins pipelines learning tools bench)
if(MF_TSAN)
  set(mf_test_parts graph plugins)
endif()
foreach(part ${mf_test_parts})
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${part}/CMakeLists.txt")
    add_subdirectory(${part})
  endif()
endforeach()
# libFuzzer targets and their seed corpora (clang builds with MF_FUZZ; tools/fuzz.sh runs them).
if(MF_FUZZ)
  add_subdirectory(fuzz)
endif()

# Every test binary (mf_add_test), as one target: the tsan preset builds only this, not the tools.
get_property(mf_test_targets GLOBAL PROPERTY MF_TEST_TARGETS)
add_custom_target(mf_test_binaries)
if(mf_test_targets)
  add_dependencies(mf_test_binaries ${mf_test_targets})
endif()
