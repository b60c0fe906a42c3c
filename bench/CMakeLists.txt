# Google Benchmark binaries, one per area; each file is added when it exists.
file(GLOB mf_bench_lists "${CMAKE_CURRENT_SOURCE_DIR}/*.cmake")
foreach(list ${mf_bench_lists})
  include(${list})
endforeach()
