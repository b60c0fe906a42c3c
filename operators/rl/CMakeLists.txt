# Shared RL numerics: rollout buffer, GAE/returns, running normalisers, advantage normalisation,
# minibatch sampling, replay buffer. Depends on Eigen and mf_base only (never on graph/).
add_library(mf_rl STATIC
  rollout_buffer.cc
  gae.cc
  running_norm.cc
  advantage_norm.cc
  minibatch.cc
  replay_buffer.cc)
target_include_directories(mf_rl PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}> $<INSTALL_INTERFACE:include/marlflow>)
target_link_libraries(mf_rl PUBLIC mf_base Eigen3::Eigen)
add_library(marlflow::rl ALIAS mf_rl)
