mf_add_test(rl_gae_test SOURCES gae_test.cc LIBS mf_rl)
mf_add_test(rl_rollout_buffer_test SOURCES rollout_buffer_test.cc LIBS mf_rl)
mf_add_test(rl_running_norm_test SOURCES running_norm_test.cc LIBS mf_rl)
mf_add_test(rl_advantage_norm_test SOURCES advantage_norm_test.cc LIBS mf_rl)
mf_add_test(rl_minibatch_test SOURCES minibatch_test.cc LIBS mf_rl)
mf_add_test(rl_replay_buffer_test SOURCES replay_buffer_test.cc LIBS mf_rl)
# Own binary: replaces the global operator new to count allocations in the hot paths.
mf_add_test(rl_no_alloc_test SOURCES no_alloc_test.cc LIBS mf_rl)
