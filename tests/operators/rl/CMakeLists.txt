mf_add_test(rl_gae_test SOURCES gae_test.cc LIBS mf_rl)
mf_add_test(rl_rollout_buffer_test SOURCES rollout_buffer_test.cc LIBS mf_rl)




# Own binary: replaces the global operator new to count allocations in the hot paths.

