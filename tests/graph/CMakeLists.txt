mf_add_test(mf_graph_tests
  SOURCES validate_test.cc pipeline_load_test.cc extends_test.cc evaluation_section_test.cc
    executor_test.cc harness_test.cc registry_test.cc resource_deps_test.cc contract_builder_test.cc
    value_test.cc
  LIBS mf_graph_testing)
target_compile_options(mf_graph_tests PRIVATE ${MF_GCC12_STRING_WORKAROUND})

# The CLI tests run the marlflow binary, which the tsan build does not make.
if(NOT MF_TSAN)
  mf_add_test(mf_cli_tests SOURCES cli_test.cc LIBS mf_graph)
  target_compile_options(mf_cli_tests PRIVATE ${MF_GCC12_STRING_WORKAROUND})
  if(TARGET marlflow)
    add_dependencies(mf_cli_tests marlflow)
  endif()
  if(TARGET mf_plugin_mappo)  # ValidateRefusesAnActorWhoseEnvIsMissing loads pipelines/mappo.json
    add_dependencies(mf_cli_tests mf_plugin_mappo)
  endif()
endif()
