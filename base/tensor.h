// Tensor: row-major, 64-byte aligned, f32 or i32, with a fixed-capacity Shape. The one tensor
// type of graph port values and of StateDict (checkpoints, hot swaps). A Tensor reallocates only
// when its capacity is too small, so operators size outputs in open() and process() never
// allocates.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace mf {

// Type keys of tensor values, used in contracts and diagnostics.
inline constexpr std::string_view kTypeTensorF32 = "tensor.f32";
inline constexpr std::string_view kTypeTensorI32 = "tensor.i32";

enum class DType : uint8_t { kF32, kI32 };

std::string_view dtype_type_key(DType dtype);  // "tensor.f32" / "tensor.i32"
size_t dtype_size(DType dtype);                // bytes per element (4)

// Fixed-capacity shape (no heap): up to kMaxRank dims of int64.
class Shape {
 public:
  static constexpr int kMaxRank = 6;
  Shape() = default;
  Shape(std::initializer_list<int64_t> dims);
  static Shape from(const std::vector<int64_t>& dims);

  int rank() const { return rank_; }
  size_t size() const { return static_cast<size_t>(rank_); }
  bool empty() const { return rank_ == 0; }
  int64_t operator[](int i) const { return d_[static_cast<size_t>(i)]; }
  int64_t& operator[](int i) { return d_[static_cast<size_t>(i)]; }
  const int64_t* begin() const { return d_.data(); }
  const int64_t* end() const { return d_.data() + rank_; }
  void push_back(int64_t v);
  int64_t numel() const;  // 1 for rank 0
  // The element count, or nullopt when a dim is negative or the count times the element size
  // (4 bytes) does not fit in int64: 2^40 x 2^40 must not wrap to 0 and "succeed".
  std::optional<int64_t> checked_numel() const;
  std::vector<int64_t> to_vector() const { return {begin(), end()}; }
  std::string to_string() const;  // "[3, 4]"
  bool operator==(const Shape& o) const;
  bool operator!=(const Shape& o) const { return !(*this == o); }

 private:
  std::array<int64_t, kMaxRank> d_{};
  int rank_ = 0;
};

class Tensor {
 public:
  Tensor() = default;
  Tensor(DType dtype, const Shape& shape);  // zero-filled
  Tensor(const Tensor& other);              // deep copy
  Tensor& operator=(const Tensor& other);
  Tensor(Tensor&& other) noexcept = default;
  Tensor& operator=(Tensor&& other) noexcept = default;
  ~Tensor() = default;

  DType dtype() const { return dtype_; }
  std::string_view type_key() const { return dtype_type_key(dtype_); }
  const Shape& shape() const { return shape_; }
  int rank() const { return shape_.rank(); }
  int64_t dim(int i) const { return shape_[i]; }
  int64_t numel() const { return numel_; }
  int64_t rows() const { return shape_.rank() ? shape_[0] : 1; }  // first dim
  int64_t row_size() const;                                       // elements per row
  size_t bytes() const { return static_cast<size_t>(numel_) * dtype_size(dtype_); }
  size_t capacity_bytes() const { return capacity_; }

  // New shape (and optionally dtype); reallocates only when capacity is too small.
  // Contents are unspecified after a resize that changes the shape; newly allocated memory is zero.
  // Throws std::length_error for a shape without a checked_numel and std::bad_alloc when the
  // memory cannot be had (the executor and the checkpoint reader turn both into errors); the
  // tensor is unchanged then.
  void resize(const Shape& shape);
  void resize(DType dtype, const Shape& shape);

  template <class T>
  T* data() {
    return reinterpret_cast<T*>(storage_.get());
  }
  template <class T>
  const T* data() const {
    return reinterpret_cast<const T*>(storage_.get());
  }
  float* f32() { return data<float>(); }
  const float* f32() const { return data<float>(); }
  int32_t* i32() { return data<int32_t>(); }
  const int32_t* i32() const { return data<int32_t>(); }
  template <class T>
  T* row(int64_t r) {
    return data<T>() + r * row_size();
  }
  template <class T>
  const T* row(int64_t r) const {
    return data<T>() + r * row_size();
  }

  void fill_zero();
  // Copies shape, dtype and contents (reallocates only when needed).
  void copy_from(const Tensor& other);
  // Same dtype, shape and bytes.
  bool bitwise_equal(const Tensor& other) const;

 private:
  struct AlignedFree {
    void operator()(std::byte* p) const;
  };
  DType dtype_ = DType::kF32;
  Shape shape_;
  int64_t numel_ = 0;
  size_t capacity_ = 0;
  std::unique_ptr<std::byte[], AlignedFree> storage_;
};

}  // namespace mf
