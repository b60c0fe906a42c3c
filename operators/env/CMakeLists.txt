# simple_spread_v3 environment library (no dependency on graph/), golden-file replay.
add_library(mf_env STATIC simple_spread.cc pettingzoo_rng.cc golden.cc)
target_link_libraries(mf_env PUBLIC mf_base PRIVATE nlohmann_json::nlohmann_json)
target_include_directories(mf_env PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>)
set_target_properties(mf_env PROPERTIES POSITION_INDEPENDENT_CODE ON)
# sqrt without errno bookkeeping, so lane loops vectorise (results are unchanged: IEEE sqrt is
# exact-rounded either way; exp/log1p are still glibc calls).
target_compile_options(mf_env PRIVATE -fno-math-errno)
add_library(marlflow::env ALIAS mf_env)

# Graph wrappers (env.simple_spread, env.reset, env.observe, env.step).
add_library(mf_env_ops STATIC env_ops.cc)
target_link_libraries(mf_env_ops PUBLIC mf_graph mf_env)
target_compile_options(mf_env_ops PRIVATE ${MF_GCC12_STRING_WORKAROUND})
