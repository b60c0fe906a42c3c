#include "graph/value.h"

#include <cstdlib>
#include <cstring>

namespace mf {

std::string_view dtype_type_key(DType dtype) {
  return dtype == DType::kF32 ? kTypeTensorF32 : kTypeTensorI32;
}

size_t dtype_size(DType) {
  return 4;
}

Shape::Shape(std::initializer_list<int64_t> dims) {
  for (int64_t d : dims) push_back(d);
}

Shape Shape::from(const std::vector<int64_t>& dims) {
  Shape s;
  for (int64_t d : dims) s.push_back(d);
  return s;
}

void Shape::push_back(int64_t v) {
  if (rank_ < kMaxRank) d_[static_cast<size_t>(rank_++)] = v;
}

int64_t Shape::numel() const {
  int64_t n = 1;
  for (int i = 0; i < rank_; ++i) n *= d_[static_cast<size_t>(i)];
  return n;
}

std::string Shape::to_string() const {
  std::string s = "[";
  for (int i = 0; i < rank_; ++i) {
    if (i) s += ", ";
    s += std::to_string(d_[static_cast<size_t>(i)]);
  }
  return s + "]";
}

bool Shape::operator==(const Shape& o) const {
  if (rank_ != o.rank_) return false;
  for (int i = 0; i < rank_; ++i)
    if (d_[static_cast<size_t>(i)] != o.d_[static_cast<size_t>(i)]) return false;
  return true;
}

void Tensor::AlignedFree::operator()(std::byte* p) const {
  std::free(p);
}

Tensor::Tensor(DType dtype, const Shape& shape) {
  resize(dtype, shape);
}

Tensor::Tensor(const Tensor& other) {
  copy_from(other);
}

Tensor& Tensor::operator=(const Tensor& other) {
  if (this != &other) copy_from(other);
  return *this;
}

int64_t Tensor::row_size() const {
  if (shape_.rank() == 0) return numel_;
  return shape_[0] == 0 ? 0 : numel_ / shape_[0];
}

void Tensor::resize(const Shape& shape) {
  resize(dtype_, shape);
}

void Tensor::resize(DType dtype, const Shape& shape) {
  dtype_ = dtype;
  shape_ = shape;
  numel_ = shape.numel();
  size_t need = bytes();
  if (need > capacity_ || !storage_) {
    size_t cap = (need + 63) / 64 * 64;
    if (cap == 0) cap = 64;
    auto* p = static_cast<std::byte*>(std::aligned_alloc(64, cap));
    std::memset(p, 0, cap);
    storage_.reset(p);
    capacity_ = cap;
  }
}

void Tensor::fill_zero() {
  if (storage_) std::memset(storage_.get(), 0, bytes());
}

void Tensor::copy_from(const Tensor& other) {
  resize(other.dtype_, other.shape_);
  if (other.bytes() > 0) std::memcpy(storage_.get(), other.storage_.get(), other.bytes());
}

bool Tensor::bitwise_equal(const Tensor& other) const {
  if (dtype_ != other.dtype_ || shape_ != other.shape_) return false;
  if (bytes() == 0) return true;
  return std::memcmp(storage_.get(), other.storage_.get(), bytes()) == 0;
}

int MetricRecord::add(std::string name, double initial) {
  entries_.emplace_back(std::move(name), initial);
  return static_cast<int>(entries_.size()) - 1;
}

int MetricRecord::index_of(std::string_view name) const {
  for (size_t i = 0; i < entries_.size(); ++i)
    if (entries_[i].first == name) return static_cast<int>(i);
  return -1;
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
