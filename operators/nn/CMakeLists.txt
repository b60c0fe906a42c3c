# Neural networks on Eigen: tape, modules, optimisers; parameters and optimiser moments save
# into the one mf::StateDict. Depends on Eigen and base/ only (never on graph/).
set(mf_nn_sources params.cc gemm.cc tape.cc init.cc modules.cc optim.cc)

add_library(mf_nn ${mf_nn_sources})
target_include_directories(mf_nn PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}> $<INSTALL_INTERFACE:include/marlflow>)
target_link_libraries(mf_nn PUBLIC Eigen3::Eigen mf_base)
add_library(marlflow::nn ALIAS mf_nn)
# GCC 12 reports false "maybe-uninitialized" inside its AVX-512 intrinsics when Eigen's kernels
# are inlined (-march=native on this CPU); every translation unit using these headers needs it.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  target_compile_options(mf_nn PUBLIC -Wno-maybe-uninitialized)
endif()
# sqrt without errno lets GCC vectorise the optimiser loops (results are identical: IEEE sqrt).
set_source_files_properties(optim.cc PROPERTIES COMPILE_OPTIONS -fno-math-errno)
