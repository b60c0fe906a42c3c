# Google Benchmark binaries, one per area; each bench/<area>.cmake is included when benches are on.
if(NOT MF_BUILD_BENCH)
  return()
endif()
file(GLOB mf_bench_lists "${CMAKE_CURRENT_SOURCE_DIR}/*.cmake")
foreach(list ${mf_bench_lists})
  include(${list})
endforeach()
