# Built-in operator wrappers registered in builtins.cc (env, curriculum, metrics, policy).
target_link_libraries(marlflow PRIVATE mf_env_ops mf_curriculum_ops mf_metrics_ops mf_policy_ops)
