// StateDict: named tensors, scalars, integers and strings; the unit of checkpoints and hot swaps.
// The nn library saves its parameters and optimiser moments here as f32 [rows, cols] tensors
// (put_matrix / get_matrix), so a network's state goes to a checkpoint without conversion.
#pragma once

#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "base/status.h"
#include "base/tensor.h"

namespace mf {

struct StateDict {
  std::map<std::string, Tensor> tensors;
  std::map<std::string, double> scalars;
  std::map<std::string, int64_t> ints;
  std::map<std::string, std::string> strings;

  bool empty() const {
    return tensors.empty() && scalars.empty() && ints.empty() && strings.empty();
  }
  // The bytes of every tensor's data (what validation's memory estimate predicts as `saved`).
  int64_t tensor_bytes() const {
    int64_t n = 0;
    for (const auto& [name, t] : tensors) n += static_cast<int64_t>(t.bytes());
    return n;
  }
  // Prefixes every key with `prefix` + "." and merges into this dict.
  void merge_prefixed(const std::string& prefix, const StateDict& other);
  // The same, moving other's entries (no second copy of its tensors while both are alive).
  void merge_prefixed(const std::string& prefix, StateDict&& other);
  // The entries whose key starts with `prefix` + ".", with the prefix removed.
  StateDict sub(const std::string& prefix) const;

  // Stores rows x cols values (row-major) as the f32 tensor `name` of shape [rows, cols]; double
  // values are rounded to float.
  template <class T>
  void put_matrix(const std::string& name, int64_t rows, int64_t cols, const T* data);
  // Copies the f32 tensor `name` into out; an error names the tensor when it is missing, not
  // f32 or not of shape [rows, cols].
  template <class T>
  Status get_matrix(const std::string& name, int64_t rows, int64_t cols, T* out) const;
  Status get_scalar(const std::string& name, double& out) const;
  Status get_int(const std::string& name, int64_t& out) const;
  // An error naming the first tensor whose key starts with `prefix` and is not one of `names`
  // (state of a differently shaped network must not load silently).
  Status check_no_extra_tensors(const std::string& prefix,
                                const std::vector<std::string>& names) const;

  // JSON form: {"tensors": {name: {"dtype","shape","data"}}, "scalars", "ints", "strings"}.
  // Floats are written with enough digits to round-trip exactly.
  nlohmann::json to_json() const;
  static Result<StateDict> from_json(const nlohmann::json& j);
};

}  // namespace mf
