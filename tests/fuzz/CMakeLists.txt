# libFuzzer targets (MF_FUZZ; Clang): each reads one
# input and must never crash, hang, leak or overflow. tools/fuzz.sh builds their seed corpora
# (fuzz_seeds, the shipped pipelines, the golden cases, checkpoints of real runs) and runs each
# for a fixed time; the tests below replay what is committed in regressions/ and the seeds that
# exist in the tree, so a fixed bug stays fixed in every debug build.
function(mf_add_fuzzer name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  target_compile_definitions(${name} PRIVATE
    MF_SOURCE_DIR="${PROJECT_SOURCE_DIR}" MF_ALGO_PLUGIN_DIR="${PROJECT_BINARY_DIR}/plugins")
endfunction()

# Coverage counters and comparison hooks (-fsanitize=fuzzer-no-link) in the libraries that read
# the fuzzed inputs, so that the fuzzers are guided by what they reach there. Not in the numeric
# libraries (nn, the algorithms), where comparison hooks in every loop would slow the whole debug
# suite and guide no fuzzer.
foreach(lib mf_base mf_graph mf_core_ops mf_train mf_rl mf_env)
  target_compile_options(${lib} PRIVATE -fsanitize=fuzzer-no-link)
endforeach()

add_library(mf_fuzz_support STATIC checksum_repair.cc)
target_link_libraries(mf_fuzz_support PUBLIC mf_base nlohmann_json::nlohmann_json ${mf_train_xxhash_lib})
target_include_directories(mf_fuzz_support PUBLIC ${PROJECT_SOURCE_DIR})

mf_add_fuzzer(fuzz_pipeline SOURCES pipeline_fuzz.cc ${PROJECT_SOURCE_DIR}/tests/pipelines/pipeline_env.cc
  LIBS mf_graph mf_core_ops mf_env_ops mf_curriculum_ops mf_metrics_ops mf_policy_ops mf_train)
add_dependencies(fuzz_pipeline mf_plugin_mappo mf_plugin_ippo mf_plugin_qmix mf_plugin_gacrl)
mf_add_fuzzer(fuzz_checkpoint SOURCES checkpoint_fuzz.cc LIBS mf_train mf_fuzz_support)
mf_add_fuzzer(fuzz_replay_checkpoint SOURCES replay_checkpoint_fuzz.cc
  LIBS mf_train mf_rl mf_fuzz_support)
mf_add_fuzzer(fuzz_golden SOURCES golden_fuzz.cc LIBS mf_env)

add_executable(fuzz_seeds fuzz_seeds.cc)
target_link_libraries(fuzz_seeds PRIVATE mf_train mf_rl)

# Regression runs: every committed input (regressions/<target>/) and the in-tree seeds, once each.
set(mf_fuzz_regressions "${CMAKE_CURRENT_SOURCE_DIR}/regressions")
foreach(t fuzz_pipeline fuzz_checkpoint fuzz_replay_checkpoint fuzz_golden)
  set(dirs "")
  if(IS_DIRECTORY "${mf_fuzz_regressions}/${t}")
    list(APPEND dirs "${mf_fuzz_regressions}/${t}")
  endif()
  if(t STREQUAL "fuzz_pipeline")
    list(APPEND dirs "${PROJECT_SOURCE_DIR}/pipelines")
  elseif(t STREQUAL "fuzz_golden" AND IS_DIRECTORY "${PROJECT_SOURCE_DIR}/../shared/golden/simple_spread_v3")
    list(APPEND dirs "${PROJECT_SOURCE_DIR}/../shared/golden/simple_spread_v3")
  endif()
  if(dirs)
    add_test(NAME Fuzz.${t}.Regressions COMMAND ${t} -runs=0 ${dirs}
      WORKING_DIRECTORY "${PROJECT_SOURCE_DIR}")
    if(MF_TEST_ENVIRONMENT)
      set_tests_properties(Fuzz.${t}.Regressions PROPERTIES ENVIRONMENT "${MF_TEST_ENVIRONMENT}")
    endif()
  endif()
endforeach()
