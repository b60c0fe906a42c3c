# mf_nn for its SIMD target mask (nn/simd.h), which the env's dispatched loops share.
mf_add_test(env_simple_spread_test SOURCES simple_spread_test.cc LIBS mf_env mf_nn)
mf_add_test(env_golden_test SOURCES golden_test.cc LIBS mf_env)
add_subdirectory(ops)  # operator wrappers and reference pipelines (mf_*_ops)
