// Port values: Tensor (base/tensor.h), scalar (double), metric records.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "base/tensor.h"

namespace mf {

// Type keys of the other port values (the tensor keys are in base/tensor.h).
inline constexpr std::string_view kTypeScalarF64 = "scalar.f64";
inline constexpr std::string_view kTypeMetrics = "metrics";

// A fixed set of named doubles: names are fixed in open(), values updated in process().
class MetricRecord {
 public:
  int add(std::string name, double initial = 0.0);  // returns the index
  int index_of(std::string_view name) const;        // -1 when absent
  // An index outside the record throws std::out_of_range (the executor reports it as the node's
  // error): an operator that fills more values than it declared is a bug to name, not a write
  // past the end.
  void set(int index, double v) { entries_[checked(index)].second = v; }
  double get(int index) const { return entries_[checked(index)].second; }
  bool set(std::string_view name, double v);  // false when absent
  size_t size() const { return entries_.size(); }
  void clear() { entries_.clear(); }
  const std::vector<std::pair<std::string, double>>& entries() const { return entries_; }

 private:
  size_t checked(int index) const {
    if (index < 0 || static_cast<size_t>(index) >= entries_.size()) throw_out_of_range(index);
    return static_cast<size_t>(index);
  }
  [[noreturn]] void throw_out_of_range(int index) const;
  std::vector<std::pair<std::string, double>> entries_;
};

enum class ValueKind : uint8_t { kNone, kTensor, kScalar, kMetrics };

// One port value. The kind follows the port's type key.
struct Value {
  ValueKind kind = ValueKind::kNone;
  Tensor tensor;
  double scalar = 0.0;
  MetricRecord metrics;

  std::string_view type_key() const;
  void copy_from(const Value& other);  // no allocation when capacities suffice
  void fill_zero();
  bool bitwise_equal(const Value& other) const;
};

// kind for a type key ("tensor.*" -> kTensor, "scalar.f64" -> kScalar, "metrics" -> kMetrics).
ValueKind value_kind_of(std::string_view type_key);
// dtype for a tensor type key; false if not a tensor key.
bool dtype_of(std::string_view type_key, DType* dtype);

}  // namespace mf
