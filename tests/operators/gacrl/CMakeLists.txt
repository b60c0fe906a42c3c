mf_add_test(gacrl_radius_graph_test SOURCES radius_graph_test.cc LIBS mf_gacrl)
mf_add_test(gacrl_entity_encoder_test SOURCES entity_encoder_test.cc LIBS mf_gacrl)
mf_add_test(gacrl_policy_test SOURCES policy_test.cc LIBS mf_gacrl)
