# The ground floor (base/).
mf_add_test(base_tests SOURCES schedule_test.cc tensor_test.cc json_read_test.cc portable_math_test.cc
  LIBS mf_base)
