# PPO training throughput (rollout + update, env-steps/s) for MAPPO and IPPO, 1 and 2 threads.
mf_add_bench(ppo_bench SOURCES ${CMAKE_CURRENT_LIST_DIR}/ppo_bench.cc LIBS mf_ppo_train)
