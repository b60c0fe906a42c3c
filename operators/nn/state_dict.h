// Named state: tensors (shape + float32 data), scalars (double) and integers (int64), the
// in-memory form of a checkpoint. Several networks, optimisers and extra counters share one
// StateDict under different name prefixes ("actor/", "actor_opt/", "train/").
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "operators/nn/status.h"

namespace mf::nn {

struct Tensor {
  std::vector<int64_t> shape;
  std::vector<float> data;
};

class StateDict {
 public:
  // Where this state came from (a file path after read_checkpoint); used in error messages.
  std::string source = "<memory>";
  std::map<std::string, Tensor, std::less<>> tensors;
  std::map<std::string, double, std::less<>> scalars;
  std::map<std::string, int64_t, std::less<>> integers;

  template <class T>
  void put(std::string name, int64_t rows, int64_t cols, const T* data);
  // Copies a tensor of exactly rows x cols into out; errors name the source and the tensor.
  template <class T>
  Status get(std::string_view name, int64_t rows, int64_t cols, T* out) const;
  Status get_scalar(std::string_view name, double& out) const;
  Status get_integer(std::string_view name, int64_t& out) const;
  // Error if any entry's name starts with none of the prefixes (an "extra" name).
  Status check_no_extra(const std::vector<std::string>& prefixes) const;
  // Error if any tensor under prefix is not in names.
  Status check_no_extra_under(std::string_view prefix, const std::vector<std::string>& names) const;
};

}  // namespace mf::nn
