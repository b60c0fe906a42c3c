mf_add_test(ppo_learning_test SOURCES ppo_learning_test.cc LIBS mf_ppo_train)
