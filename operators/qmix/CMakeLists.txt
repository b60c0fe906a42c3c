# QMIX numerics (agent Q network, monotonic mixer, targets, TD update in fixed blocks). Depends on
# nn, base and gacrl's entity input (the entity agent) only, never on graph/; the training loop
# is the pipeline (plugins/qmix).
add_library(mf_qmix STATIC qmix.cc)
target_include_directories(mf_qmix PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>)
target_link_libraries(mf_qmix PUBLIC mf_nn mf_gacrl mf_base)
set_target_properties(mf_qmix PROPERTIES POSITION_INDEPENDENT_CODE ON)
add_library(marlflow::qmix ALIAS mf_qmix)
