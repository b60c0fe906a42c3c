#include "base/tensor.h"

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <new>
#include <stdexcept>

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

std::optional<int64_t> Shape::checked_numel() const {
  int64_t n = 1;
  for (int i = 0; i < rank_; ++i) {
    const int64_t d = d_[static_cast<size_t>(i)];
    if (d < 0 || __builtin_mul_overflow(n, d, &n)) return std::nullopt;
  }
  int64_t bytes = 0;
  if (__builtin_mul_overflow(n, int64_t{4}, &bytes)) return std::nullopt;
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
  const std::optional<int64_t> numel = shape.checked_numel();
  if (!numel)
    throw std::length_error(
        "tensor shape " + shape.to_string() +
        (std::any_of(shape.begin(), shape.end(), [](int64_t d) { return d < 0; })
             ? " has a negative dim"
             : " has more bytes than fit in 64 bits"));
  const size_t need = static_cast<size_t>(*numel) * dtype_size(dtype);
  if (need > capacity_ || !storage_) {
    size_t cap = (need + 63) / 64 * 64;  // need < 2^63: no overflow
    if (cap == 0) cap = 64;
    auto* p = static_cast<std::byte*>(std::aligned_alloc(64, cap));
    if (p == nullptr) throw std::bad_alloc();
    std::memset(p, 0, cap);
    storage_.reset(p);
    capacity_ = cap;
  }
  dtype_ = dtype;
  shape_ = shape;
  numel_ = *numel;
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

}  // namespace mf
