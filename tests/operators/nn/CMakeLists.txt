# Tests of operators/nn (mf_nn): gradient checks, GEMM kernel, optimisers, saved state, modules and
# small learning problems; the allocation counter has its own binary because it replaces the
# global allocation functions.
foreach(t tape gemm vector_math elementwise modules optim state)
  mf_add_test(mf_nn_${t}_test SOURCES ${t}_test.cc LIBS mf_nn)
endforeach()
mf_add_test(mf_nn_alloc_test SOURCES alloc_test.cc LIBS mf_nn)
# Address independence: same inputs at every float offset of a cache line / after junk
# allocations give the same bits (nn ops, modules, optimisers; rl statistics; PPO training on the
# actor / critic units over simple_spread rollouts).
mf_add_test(mf_nn_alignment_invariance_test SOURCES alignment_invariance_test.cc LIBS mf_nn)
mf_add_test(ppo_alignment_invariance_test SOURCES ppo_alignment_invariance_test.cc
  LIBS mf_ppo mf_rl mf_env)
