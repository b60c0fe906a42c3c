// Matrix types of the nn library: row-major Eigen matrices, rows = samples (envs x agents),
// columns = features, and a grow-only buffer that allocates only when asked for more than it
// ever held (so a reused tape or workspace stops allocating after its first use).
#pragma once

#include <Eigen/Core>
#include <cstddef>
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
  std::vector<T, Eigen::aligned_allocator<T>> data_;
};

// Shape or index errors in the numeric code are programming errors: they throw.
#define MF_NN_CHECK(cond, msg)                                                 \
  do {                                                                         \
    if (!(cond)) throw std::invalid_argument(std::string("mf::nn: ") + (msg)); \
  } while (0)

}  // namespace mf::nn
