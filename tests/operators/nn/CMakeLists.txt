# Tests of operators/nn (mf_nn): gradient checks, GEMM kernel, optimisers, checkpoints, modules and
# small learning problems; the allocation counter has its own binary because it replaces the
# global allocation functions.
foreach(t tape gemm modules optim checkpoint)
  mf_add_test(mf_nn_${t}_test SOURCES ${t}_test.cc LIBS mf_nn)
endforeach()
mf_add_test(mf_nn_alloc_test SOURCES alloc_test.cc LIBS mf_nn)
