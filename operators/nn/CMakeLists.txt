# Neural networks on Eigen: tape, modules, optimisers; parameters and optimiser moments save
# into the one mf::StateDict. Depends on Eigen and base/ only (never on graph/).
set(mf_nn_sources params.cc gemm.cc gemm_kernels.cc vector_math.cc simd.cc tape.cc init.cc modules.cc optim.cc
    optim_kernels.cc elementwise_kernels.cc)

add_library(mf_nn ${mf_nn_sources})
target_include_directories(mf_nn PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}> $<INSTALL_INTERFACE:include/marlflow>)
target_link_libraries(mf_nn PUBLIC Eigen3::Eigen mf_base PRIVATE hwy::hwy)
add_library(marlflow::nn ALIAS mf_nn)
# GCC 12 reports false "maybe-uninitialized" inside its AVX-512 intrinsics when Eigen's kernels
# are inlined (-march=native on this CPU); every translation unit using these headers needs it.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  target_compile_options(mf_nn PUBLIC -Wno-maybe-uninitialized)
endif()
# sqrt without errno lets GCC vectorise the optimiser loops (results are identical: IEEE sqrt).
set_source_files_properties(optim.cc PROPERTIES COMPILE_OPTIONS -fno-math-errno)
# The dispatched kernels are compiled for the x86-64-v2 baseline whatever MF_ARCH is: Highway
# then builds every target from SSE4 to AVX-512 into this one file (each with its own target
# attributes) and picks the best the CPU has at run time. Under -march=native only the build
# machine's target (and better) would exist (and Highway's target detection refuses a native
# AVX-512 baseline without its AVX3_DL target, so simd.cc is compiled alike). Neither file
# includes Eigen, so no inline function compiled here for v2 stands in for a native one.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  set_source_files_properties(gemm_kernels.cc vector_math.cc simd.cc PROPERTIES COMPILE_OPTIONS -march=x86-64-v2)
  set_source_files_properties(optim_kernels.cc PROPERTIES COMPILE_OPTIONS "-march=x86-64-v2;-fno-math-errno")
  set_source_files_properties(elementwise_kernels.cc PROPERTIES COMPILE_OPTIONS -march=x86-64-v2)
endif()
