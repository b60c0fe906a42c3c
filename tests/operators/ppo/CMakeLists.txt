mf_add_test(ppo_update_test SOURCES ppo_update_test.cc LIBS mf_ppo)
mf_add_test(ppo_gradcheck_test SOURCES ppo_gradcheck_test.cc LIBS mf_ppo)
mf_add_test(ppo_update_blocks_test SOURCES ppo_update_blocks_test.cc LIBS mf_ppo Threads::Threads)
mf_add_test(ppo_entity_actor_test SOURCES ppo_entity_actor_test.cc LIBS mf_ppo)
