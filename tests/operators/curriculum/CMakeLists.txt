mf_add_test(mf_curriculum_tests
  SOURCES shaping_test.cc curriculum_test.cc
  LIBS mf_curriculum)
