# mf_train: the training session behind `marlflow train`, `eval` and `bench train` (run
# directories, checkpoints, resume, evaluation protocol). Every *.cc here is part of it, so
# several helpers can add files without editing this one.
file(GLOB mf_train_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cc")
add_library(mf_train STATIC ${mf_train_sources})
find_library(mf_train_xxhash_lib NAMES xxhash REQUIRED)
target_link_libraries(mf_train PUBLIC mf_graph mf_metrics mf_metrics_ops mf_env_ops mf_base
  TBB::tbb nlohmann_json::nlohmann_json ${mf_train_xxhash_lib})
target_compile_options(mf_train PRIVATE ${MF_GCC12_STRING_WORKAROUND})
