#include "operators/nn/params.h"

#include <algorithm>
#include <cstring>

namespace mf::nn {

template <class T>
GradBuffer<T>::GradBuffer(const ParamStore<T>& store) : data_(store.size(), T(0)) {}

template <class T>
void GradBuffer<T>::zero() {
  std::fill(data_.begin(), data_.end(), T(0));
}

template <class T>
Param<T> ParamStore<T>::add(std::string name, int rows, int cols) {
  MF_NN_CHECK(rows >= 0 && cols >= 0, "negative parameter shape for " + name);
  MF_NN_CHECK(find(name) < 0, "duplicate parameter name " + name);
  Entry e;
  e.name = std::move(name);
  e.rows = rows;
  e.cols = cols;
  e.offset = values_.size();
  const size_t size = e.offset + padded(static_cast<size_t>(rows) * static_cast<size_t>(cols));
  // Exactly this size: resize alone grows the capacity geometrically, up to twice what the
  // tensors need, and allocated_bytes (the memory estimate's check) counts capacity.
  values_.reserve(size);
  grads_.reserve(size);
  values_.resize(size, T(0));
  grads_.resize(size, T(0));
  entries_.push_back(std::move(e));
  return Param<T>{this, static_cast<int32_t>(entries_.size() - 1)};
}

template <class T>
MatMap<T> ParamStore<T>::value(int32_t id) {
  const Entry& e = entries_[static_cast<size_t>(id)];
  return MatMap<T>(values_.data() + e.offset, e.rows, e.cols);
}

template <class T>
MatMap<T> ParamStore<T>::grad(int32_t id) {
  const Entry& e = entries_[static_cast<size_t>(id)];
  return MatMap<T>(grads_.data() + e.offset, e.rows, e.cols);
}

template <class T>
int32_t ParamStore<T>::find(std::string_view name) const {
  for (size_t i = 0; i < entries_.size(); ++i)
    if (entries_[i].name == name) return static_cast<int32_t>(i);
  return -1;
}

template <class T>
void ParamCount<T>::add(int64_t rows, int64_t cols) {
  int64_t n = 0, sum = 0, scalars = 0;
  if (__builtin_mul_overflow(rows, cols, &n) ||
      n > INT64_MAX - static_cast<int64_t>(ParamStore<T>::kAlign) ||
      __builtin_add_overflow(floats_, static_cast<int64_t>(ParamStore<T>::padded(n)), &sum) ||
      __builtin_add_overflow(scalars_, n, &scalars)) {
    floats_ = scalars_ = INT64_MAX;
  } else {
    floats_ = sum;
    scalars_ = scalars;
  }
}

template <class T>
int64_t ParamStore<T>::allocated_bytes() const {
  return static_cast<int64_t>((values_.capacity() + grads_.capacity()) * sizeof(T));
}

template <class T>
size_t ParamStore<T>::num_scalars() const {
  size_t n = 0;
  for (const Entry& e : entries_) n += static_cast<size_t>(e.rows) * static_cast<size_t>(e.cols);
  return n;
}

template <class T>
void ParamStore<T>::zero_grad() {
  if (!grads_.empty()) std::memset(grads_.data(), 0, grads_.size() * sizeof(T));
}

template <class T>
void ParamStore<T>::reduce_grads(const std::vector<const GradBuffer<T>*>& shards) {
  zero_grad();
  T* g = grads_.data();
  const size_t n = grads_.size();
  for (const GradBuffer<T>* s : shards) {
    MF_NN_CHECK(s->size() == n, "gradient shard does not match the store layout");
    const T* p = s->data();
    for (size_t i = 0; i < n; ++i) g[i] += p[i];
  }
}

template <class T>
void ParamStore<T>::save(StateDict& dict, std::string_view prefix) const {
  for (const Entry& e : entries_)
    dict.put_matrix(std::string(prefix) + e.name, e.rows, e.cols, values_.data() + e.offset);
}

template <class T>
Status ParamStore<T>::load(const StateDict& dict, std::string_view prefix) {
  std::vector<std::string> names;
  names.reserve(entries_.size());
  for (const Entry& e : entries_) {
    names.push_back(std::string(prefix) + e.name);
    Status s = dict.get_matrix(names.back(), e.rows, e.cols, values_.data() + e.offset);
    if (!s.ok()) return s;
  }
  return dict.check_no_extra_tensors(std::string(prefix), names);
}

template class GradBuffer<float>;
template class GradBuffer<double>;
template class ParamCount<float>;
template class ParamCount<double>;
template class ParamStore<float>;
template class ParamStore<double>;

}  // namespace mf::nn
