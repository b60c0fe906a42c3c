// What the MPI tests (mpi_compare_test, mpi_train_test) share: the mpirun command line of R ranks
// on this machine, and the path of a shipped pipeline. Needs MF_MPIEXEC and MF_SOURCE_DIR.
#pragma once

#include <unistd.h>

#include <string>
#include <vector>

namespace mf::testing {

inline std::vector<std::string> mpirun(int ranks) {
  std::vector<std::string> l = {MF_MPIEXEC, "-np", std::to_string(ranks), "--oversubscribe"};
  if (::geteuid() == 0) l.push_back("--allow-run-as-root");  // CI runs as root
  return l;
}

inline std::string pipeline(const std::string& name) {
  return std::string(MF_SOURCE_DIR) + "/pipelines/" + name;
}

}  // namespace mf::testing
