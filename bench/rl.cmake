# RL numerics: GAE, advantage normalisation, minibatch shuffle + gather, replay sampling.
mf_add_bench(rl_bench SOURCES ${CMAKE_CURRENT_LIST_DIR}/rl_bench.cc LIBS mf_rl)
