# Tests of the plugin kit (plugins/kit).
mf_add_test(plugin_kit_test SOURCES plugin_kit_test.cc LIBS mf_plugin_kit mf_graph_testing)
