// StateDict: named tensors, scalars, integers and strings; the unit of checkpoints and hot swaps.
#pragma once

#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "graph/status.h"
#include "graph/value.h"

namespace mf {

struct StateDict {
  std::map<std::string, Tensor> tensors;
  std::map<std::string, double> scalars;
  std::map<std::string, int64_t> ints;
  std::map<std::string, std::string> strings;

  bool empty() const {
    return tensors.empty() && scalars.empty() && ints.empty() && strings.empty();
  }
  // Prefixes every key with `prefix` + "." and merges into this dict.
  void merge_prefixed(const std::string& prefix, const StateDict& other);
  // The entries whose key starts with `prefix` + ".", with the prefix removed.
  StateDict sub(const std::string& prefix) const;

  // JSON form: {"tensors": {name: {"dtype","shape","data"}}, "scalars", "ints", "strings"}.
  // Floats are written with enough digits to round-trip exactly.
  nlohmann::json to_json() const;
  static Result<StateDict> from_json(const nlohmann::json& j);
};

}  // namespace mf
