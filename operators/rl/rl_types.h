// Small shared types of the RL library: row-major float matrix maps and named state vectors.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace mf::rl {

using RowMatrixF = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using MatrixMapF = Eigen::Map<RowMatrixF>;
using ConstMatrixMapF = Eigen::Map<const RowMatrixF>;

// Plain named vectors: the save/load form of stateful pieces (a thin wrapper converts these to
// the graph's StateDict). Keys are lower_snake, already prefixed by the caller's choice.
using NamedVectors = std::map<std::string, std::vector<double>>;

}  // namespace mf::rl
