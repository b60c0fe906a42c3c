// RunningNorm <-> StateDict scalars (exact doubles): prefix + key + "/" + index.
#pragma once

#include <string>

#include "base/state_dict.h"
#include "operators/rl/running_norm.h"

namespace mf::rl {

inline void save_norm(const RunningNorm& norm, StateDict& dict, const std::string& prefix) {
  for (const auto& [key, vec] : norm.save_state())
    for (size_t j = 0; j < vec.size(); ++j)
      dict.scalars[prefix + key + "/" + std::to_string(j)] = vec[j];
}

// Leaves norm unchanged and returns the error when an entry is missing.
inline Status load_norm(RunningNorm& norm, const StateDict& dict, const std::string& prefix) {
  NamedVectors nv = norm.save_state();  // keys and sizes
  for (auto& [key, vec] : nv)
    for (size_t j = 0; j < vec.size(); ++j) {
      Status s = dict.get_scalar(prefix + key + "/" + std::to_string(j), vec[j]);
      if (!s.ok()) return s;
    }
  std::string err;
  if (!norm.load_state(nv, "", &err)) return Status::error("'" + prefix + "': " + err);
  return Status();
}

}  // namespace mf::rl
