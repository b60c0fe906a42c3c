// Matrix types of the nn library: row-major Eigen matrices, rows = samples (envs x agents),
// columns = features, and a grow-only buffer that allocates only when asked for more than it
// ever held (so a reused tape or workspace stops allocating after its first use).
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <new>
#include <stdexcept>
#include <string>
#include <vector>

namespace mf::nn {

template <class T>
using Mat = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
template <class T>
using MatMap = Eigen::Map<Mat<T>>;
template <class T>
using CMatMap = Eigen::Map<const Mat<T>>;
// Accepts a Mat, a Map or a row block of either without copying.
template <class T>
using ConstRef = Eigen::Ref<const Mat<T>>;

// Allocates on 64-byte boundaries (a cache line, one AVX-512 vector) whatever the build's -march.
// Eigen::aligned_allocator aligns to EIGEN_MAX_ALIGN_BYTES instead: 16 in an x86-64-v2 build,
// where three buffers in four start off a line and every AVX-512 load of the dispatched kernels
// then spans two cache lines (the ReLU-mask and row-scatter loops of a GACRL run took 1.5x and
// 1.7x their time in the native build's).
template <class T>
struct CacheAlignedAllocator {
  using value_type = T;
  static constexpr std::align_val_t kAlign{64};

  CacheAlignedAllocator() = default;
  template <class U>
  CacheAlignedAllocator(const CacheAlignedAllocator<U>&) noexcept {}

  T* allocate(size_t n) {
    if (n > static_cast<size_t>(-1) / sizeof(T)) throw std::bad_array_new_length();
    return static_cast<T*>(::operator new(n * sizeof(T), kAlign));
  }
  void deallocate(T* p, size_t) noexcept { ::operator delete(p, kAlign); }
  template <class U>
  bool operator==(const CacheAlignedAllocator<U>&) const noexcept {
    return true;
  }
};

// A std::vector on 64-byte boundaries.
template <class T>
using AlignedVector = std::vector<T, CacheAlignedAllocator<T>>;

// Contiguous storage that only grows. ensure(n) returns at least n elements; it allocates only
// when n exceeds every earlier request. Contents are unspecified after growth.
template <class T>
class Buffer {
 public:
  T* ensure(size_t n) {
    // At least one element, so that an empty request still gets a real pointer: a block of an
    // Eigen map over nullptr offsets a null pointer (undefined; Clang's UBSan reports it).
    if (n > data_.size() || data_.empty()) data_.resize(n > 0 ? n : 1);
    return data_.data();
  }
  T* data() { return data_.data(); }
  const T* data() const { return data_.data(); }
  size_t capacity() const { return data_.size(); }

 private:
  AlignedVector<T> data_;
};

// Shape or index errors in the numeric code are programming errors: they throw.
#define MF_NN_CHECK(cond, msg)                                                 \
  do {                                                                         \
    if (!(cond)) throw std::invalid_argument(std::string("mf::nn: ") + (msg)); \
  } while (0)

}  // namespace mf::nn
