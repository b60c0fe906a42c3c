# Reference policies: uniform random and the assignment oracle (no dependency on graph/).
add_library(mf_policy
  random_policy.cc
  assignment.cc
  oracle_policy.cc)
target_include_directories(mf_policy PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}> $<INSTALL_INTERFACE:include/marlflow>)
target_link_libraries(mf_policy PUBLIC mf_base mf_env)
add_library(marlflow::policy ALIAS mf_policy)

# Graph wrappers (policy.random, policy.oracle).
add_library(mf_policy_ops STATIC policy_ops.cc)
target_link_libraries(mf_policy_ops PUBLIC mf_graph mf_policy mf_env_ops)
target_compile_options(mf_policy_ops PRIVATE ${MF_GCC12_STRING_WORKAROUND})
