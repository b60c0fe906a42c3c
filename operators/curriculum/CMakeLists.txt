# Reward shaping and curriculum schedules (no dependency on graph/).
add_library(mf_curriculum
  shaping.cc
  schedule.cc
  curriculum.cc)
target_include_directories(mf_curriculum PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}> $<INSTALL_INTERFACE:include/marlflow>)
target_link_libraries(mf_curriculum PUBLIC nlohmann_json::nlohmann_json)
add_library(marlflow::curriculum ALIAS mf_curriculum)
