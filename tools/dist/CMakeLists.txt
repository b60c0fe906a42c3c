# mf_dist: the ranks of an MPI job (dist.h). With MF_HAVE_MPI=0 (MF_MPI off, or no MPI found) it
# is the one-rank world, so the same callers build either way.
add_library(mf_dist STATIC dist.cc)
target_link_libraries(mf_dist PUBLIC mf_base)
if(MF_HAVE_MPI)
  target_link_libraries(mf_dist PRIVATE MPI::MPI_CXX)
  target_compile_definitions(mf_dist PRIVATE MF_HAVE_MPI=1)
else()
  target_compile_definitions(mf_dist PRIVATE MF_HAVE_MPI=0)
endif()
