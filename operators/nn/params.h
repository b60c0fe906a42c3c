// Parameters live in one contiguous value buffer and one same-shaped gradient buffer per
// ParamStore, so optimisers and gradient clipping are single passes over flat arrays.
// Each tensor starts on a 64-byte boundary; the padding between tensors stays zero.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "base/state_dict.h"
#include "operators/nn/tensor.h"

namespace mf::nn {

template <class T>
class ParamStore;

// Handle to one parameter tensor of a store. Cheap to copy.
template <class T>
struct Param {
  ParamStore<T>* store = nullptr;
  int32_t id = -1;

  bool valid() const { return store != nullptr && id >= 0; }
  MatMap<T> value() const;
  MatMap<T> grad() const;
  int rows() const;
  int cols() const;
  size_t offset() const;
};

// Gradient storage with the same flat layout as a store's; one per row shard when gradients
// are computed by several threads, summed afterwards in a fixed order (see reduce_grads).
template <class T>
class GradBuffer {
 public:
  explicit GradBuffer(const ParamStore<T>& store);
  T* data() { return data_.data(); }
  const T* data() const { return data_.data(); }
  size_t size() const { return data_.size(); }
  void zero();

 private:
  AlignedVector<T> data_;
};

// The floats a ParamStore will hold for a set of tensors, counted before anything is built (the
// memory estimate of validation): add() pads each tensor as ParamStore::add does. Saturates at
// INT64_MAX instead of overflowing.
template <class T>
class ParamCount {
 public:
  void add(int64_t rows, int64_t cols);
  int64_t floats() const { return floats_; }    // padding included, as the store holds them
  int64_t scalars() const { return scalars_; }  // without padding, as a StateDict holds them
  // floats() * copies * sizeof(T): e.g. 4 copies for values, gradients and Adam's two moments.
  int64_t bytes(int64_t copies) const { return times(floats_, copies); }
  // scalars() * copies * sizeof(T): what save() of that many same-layout buffers puts in a
  // StateDict (e.g. 3: values and Adam's two moments).
  int64_t saved_bytes(int64_t copies) const { return times(scalars_, copies); }

 private:
  static int64_t times(int64_t n, int64_t copies) {
    const int64_t per = copies * static_cast<int64_t>(sizeof(T));
    return per > 0 && n > INT64_MAX / per ? INT64_MAX : n * per;
  }
  int64_t floats_ = 0, scalars_ = 0;
};

// A network's memory before it is built (validation's estimate): `held` is what it allocates at
// construction (stores with their gradients, optimiser state, target copies), `saved` what its
// save_state puts in a StateDict (a checkpoint's copy).
struct NetworkBytes {
  int64_t held = 0;
  int64_t saved = 0;
};

template <class T>
class ParamStore {
 public:
  struct Entry {
    std::string name;
    int rows = 0;
    int cols = 0;
    size_t offset = 0;
  };
  static constexpr size_t kAlign = 64 / sizeof(T);

  ParamStore() = default;
  // Params hold a pointer to their store: it must neither be copied nor moved.
  ParamStore(const ParamStore&) = delete;
  ParamStore& operator=(const ParamStore&) = delete;

  // Registers a zero-initialised tensor. Names must be unique in the store.
  Param<T> add(std::string name, int rows, int cols);

  MatMap<T> value(int32_t id);
  MatMap<T> grad(int32_t id);
  const Entry& entry(int32_t id) const { return entries_[static_cast<size_t>(id)]; }
  const std::vector<Entry>& entries() const { return entries_; }
  int32_t find(std::string_view name) const;  // -1 if absent

  // Flat buffers (size() elements, padding included).
  T* values() { return values_.data(); }
  const T* values() const { return values_.data(); }
  T* grads() { return grads_.data(); }
  const T* grads() const { return grads_.data(); }
  size_t size() const { return values_.size(); }
  size_t num_scalars() const;  // without padding
  // Bytes the value and gradient buffers hold (their capacity: what the memory estimate predicts
  // through ParamCount).
  int64_t allocated_bytes() const;
  // Rows x cols padded to the 64-byte boundary each tensor starts on (add() and ParamCount).
  static size_t padded(size_t n) { return (n + kAlign - 1) / kAlign * kAlign; }

  void zero_grad();
  // grads = sum of shards in the given order (the order, not the thread count, fixes the bits).
  void reduce_grads(const std::vector<const GradBuffer<T>*>& shards);

  // Saves every tensor as prefix + name; load() requires exactly that set under prefix.
  void save(StateDict& dict, std::string_view prefix) const;
  Status load(const StateDict& dict, std::string_view prefix);

 private:
  std::vector<Entry> entries_;
  AlignedVector<T> values_;
  AlignedVector<T> grads_;
};

template <class T>
MatMap<T> Param<T>::value() const {
  return store->value(id);
}
template <class T>
MatMap<T> Param<T>::grad() const {
  return store->grad(id);
}
template <class T>
int Param<T>::rows() const {
  return store->entry(id).rows;
}
template <class T>
int Param<T>::cols() const {
  return store->entry(id).cols;
}
template <class T>
size_t Param<T>::offset() const {
  return store->entry(id).offset;
}

}  // namespace mf::nn
