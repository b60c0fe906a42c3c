# Shared PPO machinery for MAPPO and IPPO (actor, critic, update). mf_ppo depends on nn and rl
# only; mf_ppo_train adds the plain training loop over the environment (env, metrics,
# curriculum, TBB for the optional second thread). Neither depends on graph/.
add_library(mf_ppo STATIC config.cc inputs.cc actor.cc critic.cc)
target_include_directories(mf_ppo PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>)
target_link_libraries(mf_ppo PUBLIC mf_nn mf_rl mf_base)
set_target_properties(mf_ppo PROPERTIES POSITION_INDEPENDENT_CODE ON)
add_library(marlflow::ppo ALIAS mf_ppo)

add_library(mf_ppo_train STATIC trainer.cc)
target_link_libraries(mf_ppo_train PUBLIC mf_ppo mf_env mf_metrics mf_curriculum PRIVATE TBB::tbb)
set_target_properties(mf_ppo_train PROPERTIES POSITION_INDEPENDENT_CODE ON)

# Experiment driver for docs/learning.md (key=value arguments; not used by tests).
add_executable(mf_ppo_lab ppo_lab.cc)
target_link_libraries(mf_ppo_lab PRIVATE mf_ppo_train)
