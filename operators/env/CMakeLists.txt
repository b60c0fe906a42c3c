# simple_spread_v3 environment library (no dependency on graph/), golden-file replay.
add_library(mf_env STATIC simple_spread.cc step_kernels.cc pettingzoo_rng.cc golden.cc)
target_link_libraries(mf_env PUBLIC mf_base PRIVATE nlohmann_json::nlohmann_json hwy::hwy)
target_include_directories(mf_env PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>)
set_target_properties(mf_env PROPERTIES POSITION_INDEPENDENT_CODE ON)
# sqrt without errno bookkeeping, so lane loops vectorise (results are unchanged: IEEE sqrt is
# exact-rounded either way; exp/log1p are still glibc calls).
target_compile_options(mf_env PRIVATE -fno-math-errno)
# The step and observe loops are compiled for the x86-64-v2 baseline whatever MF_ARCH is, so that
# Highway builds every target into step_kernels.cc and picks the CPU's best at run time (as for
# operators/nn/gemm_kernels.cc).
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  set_source_files_properties(step_kernels.cc PROPERTIES COMPILE_OPTIONS -march=x86-64-v2)
endif()
add_library(marlflow::env ALIAS mf_env)

# Graph wrappers (env.simple_spread, env.reset, env.observe, env.step).
add_library(mf_env_ops STATIC env_ops.cc)
target_link_libraries(mf_env_ops PUBLIC mf_graph mf_env)
target_compile_options(mf_env_ops PRIVATE ${MF_GCC12_STRING_WORKAROUND})
