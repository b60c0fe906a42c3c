#include "operators/nn/optim.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>

#include "base/portable_math.h"
#include "operators/nn/optim_kernels.h"

namespace mf::nn {

namespace {
template <class T>
void save_flat(StateDict& dict, const ParamStore<T>& store, const T* flat, const std::string& p) {
  for (const auto& e : store.entries())
    dict.put_matrix(p + e.name, e.rows, e.cols, flat + e.offset);
}
template <class T>
Status load_flat(const StateDict& dict, const ParamStore<T>& store, T* flat, const std::string& p) {
  std::vector<std::string> names;
  for (const auto& e : store.entries()) {
    names.push_back(p + e.name);
    Status s = dict.get_matrix(names.back(), e.rows, e.cols, flat + e.offset);
    if (!s.ok()) return s;
  }
  return dict.check_no_extra_tensors(p, names);
}
}  // namespace

// ---------------------------------------------------------------- Adam

template <class T>
Adam<T>::Adam(ParamStore<T>& store, AdamConfig cfg)
    : store_(&store), cfg_(cfg), m_(store.size(), T(0)), v_(store.size(), T(0)) {}

template <class T>
void Adam<T>::step(T grad_scale) {
  MF_NN_CHECK(m_.size() == store_->size(), "Adam: parameters were added after construction");
  ++t_;
  const double bc1 = 1.0 - pmath::pow_int(cfg_.beta1, static_cast<uint64_t>(t_));
  const double bc2 = 1.0 - pmath::pow_int(cfg_.beta2, static_cast<uint64_t>(t_));
  kernels::AdamTerms<T> a;
  a.grad_scale = grad_scale;
  a.step_size = static_cast<T>(cfg_.lr / bc1);
  a.inv_sqrt_bc2 = static_cast<T>(1.0 / std::sqrt(bc2));
  a.b1 = static_cast<T>(cfg_.beta1);
  a.b2 = static_cast<T>(cfg_.beta2);
  a.one_b1 = static_cast<T>(1.0 - cfg_.beta1);
  a.one_b2 = static_cast<T>(1.0 - cfg_.beta2);
  a.eps = static_cast<T>(cfg_.eps);
  a.wd = static_cast<T>(cfg_.weight_decay);
  a.decay = static_cast<T>(1.0 - cfg_.lr * cfg_.weight_decay);
  a.l2 = cfg_.weight_decay != 0.0 && !cfg_.decoupled_weight_decay;
  a.decoupled = cfg_.weight_decay != 0.0 && cfg_.decoupled_weight_decay;
  const size_t n = store_->size();
  T* g = store_->grads();
  // p = decoupled ? p * decay : p;  g' = g * scale (+ wd * p for L2);
  // m = b1 m + (1 - b1) g';  v = b2 v + (1 - b2) g' g';  p -= step m / (sqrt(v) / sqrt(bc2) + eps)
  kernels::adam_update(a, n, store_->values(), g, m_.data(), v_.data());
  if (cfg_.zero_grad) std::memset(g, 0, n * sizeof(T));
}

template <class T>
void Adam<T>::save(StateDict& dict, std::string_view prefix) const {
  std::string p(prefix);
  save_flat(dict, *store_, m_.data(), p + "m/");
  save_flat(dict, *store_, v_.data(), p + "v/");
  dict.ints[p + "step"] = t_;
}

template <class T>
Status Adam<T>::load(const StateDict& dict, std::string_view prefix) {
  std::string p(prefix);
  Status s = load_flat(dict, *store_, m_.data(), p + "m/");
  if (s.ok()) s = load_flat(dict, *store_, v_.data(), p + "v/");
  if (s.ok()) s = dict.get_int(p + "step", t_);
  return s;
}

// ---------------------------------------------------------------- RMSprop

template <class T>
Rmsprop<T>::Rmsprop(ParamStore<T>& store, RmspropConfig cfg)
    : store_(&store),
      cfg_(cfg),
      v_(store.size(), T(0)),
      ga_(cfg.centered ? store.size() : 0, T(0)),
      buf_(cfg.momentum > 0 ? store.size() : 0, T(0)) {}

template <class T>
void Rmsprop<T>::step(T grad_scale) {
  MF_NN_CHECK(v_.size() == store_->size(), "Rmsprop: parameters were added after construction");
  ++t_;
  kernels::RmspropTerms<T> r;
  r.grad_scale = grad_scale;
  r.a = static_cast<T>(cfg_.alpha);
  r.one_a = static_cast<T>(1.0 - cfg_.alpha);
  r.eps = static_cast<T>(cfg_.eps);
  r.lr = static_cast<T>(cfg_.lr);
  r.wd = static_cast<T>(cfg_.weight_decay);
  r.mu = static_cast<T>(cfg_.momentum);
  r.centered = cfg_.centered;
  r.momentum = cfg_.momentum > 0;
  const size_t n = store_->size();
  T* g = store_->grads();
  // g' = g * scale + wd * p;  v = a v + (1 - a) g'^2;  avg = sqrt(v [- ga^2]) + eps;
  // p -= lr * (momentum ? (buf = mu buf + g' / avg) : g' / avg)
  kernels::rmsprop_update(r, n, store_->values(), g, v_.data(), r.centered ? ga_.data() : nullptr,
                          r.momentum ? buf_.data() : nullptr);
  if (cfg_.zero_grad) std::memset(g, 0, n * sizeof(T));
}

template <class T>
void Rmsprop<T>::save(StateDict& dict, std::string_view prefix) const {
  std::string p(prefix);
  save_flat(dict, *store_, v_.data(), p + "v/");
  if (cfg_.centered) save_flat(dict, *store_, ga_.data(), p + "g/");
  if (cfg_.momentum > 0) save_flat(dict, *store_, buf_.data(), p + "b/");
  dict.ints[p + "step"] = t_;
}

template <class T>
Status Rmsprop<T>::load(const StateDict& dict, std::string_view prefix) {
  std::string p(prefix);
  Status s = load_flat(dict, *store_, v_.data(), p + "v/");
  if (s.ok() && cfg_.centered) s = load_flat(dict, *store_, ga_.data(), p + "g/");
  if (s.ok() && cfg_.momentum > 0) s = load_flat(dict, *store_, buf_.data(), p + "b/");
  if (s.ok()) s = dict.get_int(p + "step", t_);
  return s;
}

// ---------------------------------------------------------------- clipping

template <class T>
static double sum_sq(const ParamStore<T>& store) {
  const T* g = store.grads();
  double s = 0;
  for (size_t i = 0; i < store.size(); ++i) s += static_cast<double>(g[i]) * g[i];
  return s;
}

template <class T>
double grad_norm(const ParamStore<T>& store) {
  return std::sqrt(sum_sq(store));
}

template <class T>
double grad_norm(std::span<ParamStore<T>* const> stores) {
  double s = 0;
  for (const ParamStore<T>* st : stores) s += sum_sq(*st);
  return std::sqrt(s);
}

double clip_coefficient(double norm, double max_norm) {
  return std::min(1.0, max_norm / (norm + 1e-6));
}

template <class T>
static void scale_grads(ParamStore<T>& store, T c) {
  T* g = store.grads();
  for (size_t i = 0; i < store.size(); ++i) g[i] *= c;
}

template <class T>
double clip_grad_norm(ParamStore<T>& store, double max_norm) {
  double n = grad_norm(store);
  double c = clip_coefficient(n, max_norm);
  if (c < 1.0) scale_grads(store, static_cast<T>(c));
  return n;
}

template <class T>
double clip_grad_norm(std::span<ParamStore<T>* const> stores, double max_norm) {
  double n = grad_norm(stores);
  double c = clip_coefficient(n, max_norm);
  if (c < 1.0)
    for (ParamStore<T>* st : stores) scale_grads(*st, static_cast<T>(c));
  return n;
}

template class Adam<float>;
template class Adam<double>;
template class Rmsprop<float>;
template class Rmsprop<double>;
template double grad_norm<float>(const ParamStore<float>&);
template double grad_norm<double>(const ParamStore<double>&);
template double grad_norm<float>(std::span<ParamStore<float>* const>);
template double grad_norm<double>(std::span<ParamStore<double>* const>);
template double clip_grad_norm<float>(ParamStore<float>&, double);
template double clip_grad_norm<double>(ParamStore<double>&, double);
template double clip_grad_norm<float>(std::span<ParamStore<float>* const>, double);
template double clip_grad_norm<double>(std::span<ParamStore<double>* const>, double);

}  // namespace mf::nn
