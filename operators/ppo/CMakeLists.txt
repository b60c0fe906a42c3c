# Shared PPO machinery for MAPPO and IPPO (actor, critic, update). Depends on nn, rl and gacrl's
# entity encoder (the actor's optional entity trunk) only,
# never on graph/; the training loop is the pipeline (plugins/mappo, plugins/ippo).
add_library(mf_ppo STATIC config.cc inputs.cc actor.cc critic.cc)
target_include_directories(mf_ppo PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>)
target_link_libraries(mf_ppo PUBLIC mf_nn mf_rl mf_gacrl mf_base)
set_target_properties(mf_ppo PROPERTIES POSITION_INDEPENDENT_CODE ON)
add_library(marlflow::ppo ALIAS mf_ppo)
