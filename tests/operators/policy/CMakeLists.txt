mf_add_test(mf_policy_tests
  SOURCES assignment_test.cc random_policy_test.cc oracle_policy_test.cc
          reference_policies_test.cc
  LIBS mf_policy mf_metrics mf_curriculum mf_env)
# Own binary: it replaces the global operator new to count allocations.
mf_add_test(mf_policy_no_alloc_tests
  SOURCES no_allocation_test.cc
  LIBS mf_policy mf_metrics mf_curriculum mf_env)
