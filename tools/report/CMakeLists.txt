# mf_report (tools/report/): what `marlflow compare`, `sweep`, `report` and `replay` share —
# the experiment format, finished runs read back, result statistics and files, figures (drawn by
# gnuplot) and the self-contained HTML report with its replay player. Every *.cc here is part of
# it, so several people can add files without editing this one; player.js and report.css are
# compiled in as strings (report_assets.cc, generated).
file(GLOB mf_report_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cc")
set(mf_report_assets_cc "${CMAKE_CURRENT_BINARY_DIR}/report_assets.cc")
add_custom_command(OUTPUT "${mf_report_assets_cc}"
  COMMAND ${CMAKE_COMMAND} -DOUT=${mf_report_assets_cc}
          -DDIR=${CMAKE_CURRENT_SOURCE_DIR}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_assets.cmake
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/player.js ${CMAKE_CURRENT_SOURCE_DIR}/report.css
          ${CMAKE_CURRENT_SOURCE_DIR}/embed_assets.cmake
  COMMENT "Embedding the report's player.js and report.css")
add_library(mf_report STATIC ${mf_report_sources} "${mf_report_assets_cc}")
target_include_directories(mf_report PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(mf_report PUBLIC mf_train mf_metrics mf_base nlohmann_json::nlohmann_json)
target_compile_options(mf_report PRIVATE ${MF_GCC12_STRING_WORKAROUND})
