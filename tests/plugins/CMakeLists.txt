# Tests of the plugin boundary (graph/plugin_*) and the tiny plugins they load; algorithm
# plugins' tests live in subfolders (tests/plugins/<algo>/), added when they exist.
set(MF_TEST_PLUGIN_DIR "${CMAKE_CURRENT_BINARY_DIR}/lib")

mf_add_plugin(test_alpha SOURCES test_alpha.cc OUTPUT_DIR "${MF_TEST_PLUGIN_DIR}")
mf_add_plugin(test_alpha_v2 SOURCES test_alpha.cc OUTPUT_DIR "${MF_TEST_PLUGIN_DIR}")
target_compile_definitions(mf_plugin_test_alpha_v2 PRIVATE MF_TEST_ALPHA_V2=1)
mf_add_plugin(test_beta SOURCES test_beta.cc OUTPUT_DIR "${MF_TEST_PLUGIN_DIR}")
mf_add_plugin(test_no_entry SOURCES test_no_entry.cc OUTPUT_DIR "${MF_TEST_PLUGIN_DIR}")
mf_add_plugin(test_throws SOURCES test_throws.cc OUTPUT_DIR "${MF_TEST_PLUGIN_DIR}")
mf_add_plugin(test_unprefixed SOURCES test_unprefixed.cc OUTPUT_DIR "${MF_TEST_PLUGIN_DIR}")
target_compile_definitions(mf_plugin_test_unprefixed PRIVATE MF_TEST_BAD_NAME="other.scale")
mf_add_plugin(test_unprefixed_edge SOURCES test_unprefixed.cc OUTPUT_DIR "${MF_TEST_PLUGIN_DIR}")
target_compile_definitions(mf_plugin_test_unprefixed_edge PRIVATE
  MF_TEST_BAD_NAME="test_unprefixedx.scale")

set(mf_test_plugin_targets mf_plugin_test_alpha mf_plugin_test_alpha_v2 mf_plugin_test_beta
  mf_plugin_test_no_entry mf_plugin_test_throws mf_plugin_test_unprefixed
  mf_plugin_test_unprefixed_edge)

# Hand-written descriptors the loader must refuse.
function(mf_raw_descriptor_plugin vname)
  mf_add_plugin(${vname} SOURCES test_raw_descriptor.cc OUTPUT_DIR "${MF_TEST_PLUGIN_DIR}")
  target_compile_definitions(mf_plugin_${vname} PRIVATE MF_TEST_NAME="${vname}" ${ARGN})
endfunction()
mf_raw_descriptor_plugin(test_bad_abi_major MF_TEST_ABI_MAJOR=99)
mf_raw_descriptor_plugin(test_bad_abi_minor "MF_TEST_ABI_MINOR=(MF_PLUGIN_ABI_MINOR+1)")
mf_raw_descriptor_plugin(test_bad_build_id MF_TEST_WRONG_BUILD_ID=1)
mf_raw_descriptor_plugin(test_small_descriptor MF_TEST_STRUCT_SIZE=8)
list(APPEND mf_test_plugin_targets mf_plugin_test_bad_abi_major mf_plugin_test_bad_abi_minor
  mf_plugin_test_bad_build_id mf_plugin_test_small_descriptor)

mf_add_test(plugin_loader_test SOURCES plugin_loader_test.cc LIBS mf_graph)
mf_add_test(plugin_swap_test SOURCES plugin_swap_test.cc LIBS mf_graph)
mf_add_test(plugin_pipeline_test SOURCES plugin_pipeline_test.cc LIBS mf_graph)
mf_add_test(runtime_swap_test SOURCES runtime_swap_test.cc LIBS mf_graph)
foreach(t plugin_loader_test plugin_swap_test plugin_pipeline_test runtime_swap_test)
  add_dependencies(${t} ${mf_test_plugin_targets})
  target_compile_definitions(${t} PRIVATE MF_TEST_PLUGIN_DIR="${MF_TEST_PLUGIN_DIR}")
endforeach()

# Algorithm plugins' own tests. Under ThreadSanitizer only the plugin kit's (its parallel blocks
# are what every algorithm's update shares); the algorithms' are learning runs that need every
# library, and their threads are the kit's and the executor's.
file(GLOB mf_plugin_test_dirs LIST_DIRECTORIES true "${CMAKE_CURRENT_SOURCE_DIR}/*")
foreach(d IN LISTS mf_plugin_test_dirs)
  if(MF_TSAN AND NOT d STREQUAL "${CMAKE_CURRENT_SOURCE_DIR}/kit")
    continue()
  endif()
  if(IS_DIRECTORY "${d}" AND EXISTS "${d}/CMakeLists.txt")
    add_subdirectory("${d}")
  endif()
endforeach()

# Out-of-tree plugin against an installed marlflow: install to a scratch prefix, build
# examples/plugin with find_package(marlflow), load the result. Not under ThreadSanitizer (it
# installs and builds a project, which says nothing about threads).
if(NOT MF_TSAN)
  add_executable(plugin_example_check plugin_example_check.cc)
  target_link_libraries(plugin_example_check PRIVATE mf_graph GTest::gtest GTest::gtest_main)
  add_test(NAME PluginInstall.OutOfTreeExampleBuildsAndLoads
    COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
      -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/install_test -DCHECK=$<TARGET_FILE:plugin_example_check>
      -DCXX_COMPILER=${CMAKE_CXX_COMPILER}
      -P ${CMAKE_CURRENT_SOURCE_DIR}/plugin_install_test.cmake)
  set_tests_properties(PluginInstall.OutOfTreeExampleBuildsAndLoads PROPERTIES TIMEOUT 300)
  if(MF_TEST_ENVIRONMENT)
    set_tests_properties(PluginInstall.OutOfTreeExampleBuildsAndLoads PROPERTIES
      ENVIRONMENT "${MF_TEST_ENVIRONMENT}")
  endif()
endif()
