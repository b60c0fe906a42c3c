mf_add_test(qmix_test SOURCES qmix_test.cc LIBS mf_qmix)
# Own binary: replaces the global operator new to count allocations.
mf_add_test(qmix_no_alloc_test SOURCES qmix_no_alloc_test.cc LIBS mf_qmix)
