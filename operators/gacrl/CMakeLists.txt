# GACRL numerics (radius graph, entity encoder, actor and critic learners, adaptive exploration); the
# graph wrappers are plugins/gacrl. Depends on nn, rl and base only, never on graph/
add_library(mf_gacrl STATIC radius_graph.cc entity_encoder.cc entity_input.cc policy.cc critic.cc
  actor_learner.cc critic_learner.cc adaptive_exploration.cc)
target_include_directories(mf_gacrl PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>)
target_link_libraries(mf_gacrl PUBLIC mf_nn mf_rl mf_base)
set_target_properties(mf_gacrl PROPERTIES POSITION_INDEPENDENT_CODE ON)
add_library(marlflow::gacrl ALIAS mf_gacrl)
