#include "graph/value.h"

#include <cstring>
#include <stdexcept>
#include <string>

namespace mf {

int MetricRecord::add(std::string name, double initial) {
  entries_.emplace_back(std::move(name), initial);
  return static_cast<int>(entries_.size()) - 1;
}

int MetricRecord::index_of(std::string_view name) const {
  for (size_t i = 0; i < entries_.size(); ++i)
    if (entries_[i].first == name) return static_cast<int>(i);
  return -1;
}

void MetricRecord::throw_out_of_range(int index) const {
  std::string names;
  for (const auto& [name, value] : entries_) names += (names.empty() ? "" : ", ") + name;
  throw std::out_of_range("metric record: index " + std::to_string(index) + " of a record of " +
                          std::to_string(entries_.size()) + " values (" + names + ")");
}

bool MetricRecord::set(std::string_view name, double v) {
  int i = index_of(name);
  if (i < 0) return false;
  set(i, v);
  return true;
}

std::string_view Value::type_key() const {
  switch (kind) {
    case ValueKind::kTensor:
      return tensor.type_key();
    case ValueKind::kScalar:
      return kTypeScalarF64;
    case ValueKind::kMetrics:
      return kTypeMetrics;
    case ValueKind::kNone:
      break;
  }
  return "none";
}

void Value::copy_from(const Value& other) {
  kind = other.kind;
  switch (other.kind) {
    case ValueKind::kTensor:
      tensor.copy_from(other.tensor);
      break;
    case ValueKind::kScalar:
      scalar = other.scalar;
      break;
    case ValueKind::kMetrics:
      if (metrics.size() != other.metrics.size()) {
        metrics = other.metrics;
      } else {
        for (size_t i = 0; i < other.metrics.size(); ++i)
          metrics.set(static_cast<int>(i), other.metrics.get(static_cast<int>(i)));
      }
      break;
    case ValueKind::kNone:
      break;
  }
}

void Value::fill_zero() {
  tensor.fill_zero();
  scalar = 0.0;
  for (size_t i = 0; i < metrics.size(); ++i) metrics.set(static_cast<int>(i), 0.0);
}

bool Value::bitwise_equal(const Value& other) const {
  if (kind != other.kind) return false;
  switch (kind) {
    case ValueKind::kTensor:
      return tensor.bitwise_equal(other.tensor);
    case ValueKind::kScalar:
      return std::memcmp(&scalar, &other.scalar, sizeof(double)) == 0;
    case ValueKind::kMetrics: {
      if (metrics.size() != other.metrics.size()) return false;
      for (size_t i = 0; i < metrics.size(); ++i) {
        const auto& a = metrics.entries()[i];
        const auto& b = other.metrics.entries()[i];
        if (a.first != b.first || std::memcmp(&a.second, &b.second, sizeof(double)) != 0)
          return false;
      }
      return true;
    }
    case ValueKind::kNone:
      return true;
  }
  return true;
}

ValueKind value_kind_of(std::string_view type_key) {
  if (type_key.substr(0, 7) == "tensor.") return ValueKind::kTensor;
  if (type_key == kTypeScalarF64) return ValueKind::kScalar;
  if (type_key == kTypeMetrics) return ValueKind::kMetrics;
  return ValueKind::kNone;
}

bool dtype_of(std::string_view type_key, DType* dtype) {
  if (type_key == kTypeTensorF32) {
    *dtype = DType::kF32;
    return true;
  }
  if (type_key == kTypeTensorI32) {
    *dtype = DType::kI32;
    return true;
  }
  return false;
}

}  // namespace mf
