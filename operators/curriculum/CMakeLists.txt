# Reward shaping and curricula of mf::Schedule values (no dependency on graph/).
add_library(mf_curriculum
  shaping.cc
  curriculum.cc)
target_include_directories(mf_curriculum PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}> $<INSTALL_INTERFACE:include/marlflow>)
target_link_libraries(mf_curriculum PUBLIC mf_base nlohmann_json::nlohmann_json)
add_library(marlflow::curriculum ALIAS mf_curriculum)

# Graph wrappers (curriculum.schedule, curriculum.decay, curriculum.values, curriculum.shape_reward).
add_library(mf_curriculum_ops STATIC curriculum_ops.cc)
target_link_libraries(mf_curriculum_ops PUBLIC mf_graph mf_curriculum mf_env_ops)
target_compile_options(mf_curriculum_ops PRIVATE ${MF_GCC12_STRING_WORKAROUND})
