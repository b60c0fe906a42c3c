# tools/train (TrainSession, checkpoints, plugin swap, the run directory, the evaluation
# pipeline) and the `marlflow train` command line,
# run as the real binary on the smoke pipelines in temporary directories.
set(mf_tools_test_libs mf_train mf_graph mf_core_ops mf_env_ops mf_curriculum_ops mf_metrics_ops
  mf_policy_ops)
mf_add_test(train_session_test SOURCES train_session_test.cc ../pipelines/pipeline_env.cc
  LIBS ${mf_tools_test_libs})
mf_add_test(run_dir_test SOURCES run_dir_test.cc LIBS mf_train)
mf_add_test(evaluation_pipeline_test SOURCES evaluation_pipeline_test.cc
  LIBS mf_train mf_graph_testing)
foreach(t run_dir_test evaluation_pipeline_test)
  target_compile_options(${t} PRIVATE ${MF_GCC12_STRING_WORKAROUND})
endforeach()
mf_add_test(train_cli_test SOURCES train_cli_test.cc LIBS ${mf_tools_test_libs})
target_compile_definitions(train_cli_test PRIVATE MF_MARLFLOW_BIN="$<TARGET_FILE:marlflow>")
add_dependencies(train_cli_test marlflow mf_plugin_qmix mf_plugin_gacrl)
# Faults (issue 13): fallback past bad checkpoints, a removed checkpoints/, orphan temp files,
# SIGINT / SIGTERM, a full disk, NaN weights.
mf_add_test(train_fault_cli_test SOURCES train_fault_cli_test.cc LIBS mf_train)
target_compile_definitions(train_fault_cli_test PRIVATE MF_MARLFLOW_BIN="$<TARGET_FILE:marlflow>")
add_dependencies(train_fault_cli_test marlflow)
foreach(t train_session_test train_cli_test train_fault_cli_test)
  add_dependencies(${t} mf_plugin_mappo mf_plugin_ippo)
  target_compile_definitions(${t} PRIVATE MF_ALGO_PLUGIN_DIR="${PROJECT_BINARY_DIR}/plugins")
  target_compile_options(${t} PRIVATE ${MF_GCC12_STRING_WORKAROUND})
endforeach()

# tools/report: the experiment format, the result files, the figures (drawn by the real gnuplot),
# the HTML report (html_report_test: rendering on synthetic inputs; report_browser_test: the page
# in Debian's headless Chromium, its screenshot decoded with libpng); `marlflow compare` and
# `marlflow replay` as the binary.
find_package(PNG REQUIRED)
mf_add_test(experiment_test SOURCES experiment_test.cc LIBS mf_report)
mf_add_test(results_test SOURCES results_test.cc LIBS mf_report)
mf_add_test(figures_test SOURCES figures_test.cc LIBS mf_report PNG::PNG)
mf_add_test(html_report_test SOURCES html_report_test.cc LIBS mf_report)
mf_add_test(report_browser_test SOURCES report_browser_test.cc LIBS mf_report PNG::PNG)
mf_add_test(replay_cli_test SOURCES replay_cli_test.cc LIBS mf_report)
add_dependencies(replay_cli_test marlflow mf_plugin_gacrl)
mf_add_test(compare_cli_test SOURCES compare_cli_test.cc LIBS mf_report)
add_dependencies(compare_cli_test marlflow mf_plugin_mappo mf_plugin_ippo)
mf_add_test(report_cli_test SOURCES report_cli_test.cc LIBS mf_report)
add_dependencies(report_cli_test marlflow mf_plugin_mappo)
add_dependencies(report_browser_test marlflow mf_plugin_mappo mf_plugin_gacrl)
if(MF_HAVE_MPI)
  target_compile_definitions(compare_cli_test PRIVATE MF_BUILT_WITH_MPI=1)
else()
  target_compile_definitions(compare_cli_test PRIVATE MF_BUILT_WITH_MPI=0)
endif()
# `marlflow compare` over 2 MPI ranks (tools/dist), when the build has MPI.
set(mf_mpi_tests "")
if(MF_HAVE_MPI)
  mf_add_test(mpi_compare_test SOURCES mpi_compare_test.cc LIBS mf_report)
  add_dependencies(mpi_compare_test marlflow mf_plugin_mappo mf_plugin_ippo)
  target_compile_definitions(mpi_compare_test PRIVATE MF_MPIEXEC="${MPIEXEC_EXECUTABLE}")
  # Data-parallel train: 2 ranks = one process, bytewise; resume with any rank count.
  mf_add_test(mpi_train_test SOURCES mpi_train_test.cc LIBS mf_train)
  add_dependencies(mpi_train_test marlflow mf_plugin_mappo mf_plugin_ippo mf_plugin_qmix)
  target_compile_definitions(mpi_train_test PRIVATE MF_MPIEXEC="${MPIEXEC_EXECUTABLE}")
  set(mf_mpi_tests mpi_compare_test mpi_train_test)
endif()
foreach(t replay_cli_test compare_cli_test report_cli_test report_browser_test ${mf_mpi_tests})
  target_compile_definitions(${t} PRIVATE MF_MARLFLOW_BIN="$<TARGET_FILE:marlflow>"
    MF_ALGO_PLUGIN_DIR="${PROJECT_BINARY_DIR}/plugins")
endforeach()
foreach(t experiment_test results_test figures_test html_report_test report_browser_test
    replay_cli_test compare_cli_test report_cli_test ${mf_mpi_tests})
  target_compile_options(${t} PRIVATE ${MF_GCC12_STRING_WORKAROUND})
endforeach()
