# simple_spread_v3 throughput: single-thread step+observe kernels and the TBB multi-thread loop.
mf_add_bench(env_bench SOURCES ${CMAKE_CURRENT_LIST_DIR}/env_bench.cc LIBS mf_env_bench mf_env)
