# The PPO update at mappo_converge's sizes: the actor's beside the critic's, and each alone.
mf_add_bench(ppo_update_bench SOURCES ${CMAKE_CURRENT_LIST_DIR}/ppo_update_bench.cc LIBS mf_ppo TBB::tbb)
