mf_add_test(qmix_test SOURCES qmix_test.cc LIBS mf_qmix)
