// Optimisers with PyTorch's update rules, each a single pass over a ParamStore's flat value and
// gradient buffers; gradient-norm clipping. Learning-rate schedules are mf::Schedule
// (base/schedule.h), read by the caller before each step (set_lr).
#pragma once

#include <cstdint>
#include <span>
#include <string_view>
#include <vector>

#include "base/state_dict.h"
#include "operators/nn/params.h"

namespace mf::nn {

struct AdamConfig {
  double lr = 1e-3;
  double beta1 = 0.9;
  double beta2 = 0.999;
  double eps = 1e-8;
  double weight_decay = 0.0;            // Adam: L2 added to the gradient; AdamW: decoupled
  bool decoupled_weight_decay = false;  // true = AdamW
  bool zero_grad = true;                // clear gradients in the same pass
};

// torch.optim.Adam / AdamW (amsgrad off):
//   g = scale * grad (+ wd * p for Adam);  p *= 1 - lr * wd for AdamW
//   m = b1 m + (1 - b1) g;  v = b2 v + (1 - b2) g^2
//   p -= (lr / (1 - b1^t)) * m / (sqrt(v) / sqrt(1 - b2^t) + eps)
template <class T>
class Adam {
 public:
  Adam(ParamStore<T>& store, AdamConfig cfg);
  // One update; grad_scale multiplies every gradient first (e.g. the clip coefficient).
  void step(T grad_scale = T(1));
  void set_lr(double lr) { cfg_.lr = lr; }
  double lr() const { return cfg_.lr; }
  int64_t steps() const { return t_; }
  const AdamConfig& config() const { return cfg_; }
  // Bytes of the moments (m and v: twice the store's values).
  int64_t allocated_bytes() const {
    return static_cast<int64_t>((m_.capacity() + v_.capacity()) * sizeof(T));
  }
  // Moments as prefix + "m/" + name and prefix + "v/" + name, step count as prefix + "step".
  void save(StateDict& dict, std::string_view prefix) const;
  Status load(const StateDict& dict, std::string_view prefix);

 private:
  ParamStore<T>* store_;
  AdamConfig cfg_;
  AlignedVector<T> m_, v_;
  int64_t t_ = 0;
};

// AdamW: Adam with decoupled weight decay (PyTorch default weight_decay 0.01).
template <class T>
class AdamW : public Adam<T> {
 public:
  static AdamConfig adamw(AdamConfig c) {
    c.decoupled_weight_decay = true;
    return c;
  }
  AdamW(ParamStore<T>& store, AdamConfig cfg) : Adam<T>(store, adamw(cfg)) {}
};

struct RmspropConfig {
  double lr = 1e-2;
  double alpha = 0.99;
  double eps = 1e-8;
  double weight_decay = 0.0;
  double momentum = 0.0;
  bool centered = false;
  bool zero_grad = true;
};

// torch.optim.RMSprop: g += wd p; v = a v + (1 - a) g^2; centered: ga = a ga + (1 - a) g,
// avg = sqrt(v - ga^2) + eps, else avg = sqrt(v) + eps; momentum: b = mu b + g / avg, p -= lr b;
// otherwise p -= lr g / avg.
template <class T>
class Rmsprop {
 public:
  Rmsprop(ParamStore<T>& store, RmspropConfig cfg);
  void step(T grad_scale = T(1));
  void set_lr(double lr) { cfg_.lr = lr; }
  double lr() const { return cfg_.lr; }
  int64_t steps() const { return t_; }
  // Bytes of the running averages: v, plus ga when centered and the momentum buffer when
  // momentum > 0 (state_copies of the store's values).
  int64_t allocated_bytes() const {
    return static_cast<int64_t>((v_.capacity() + ga_.capacity() + buf_.capacity()) * sizeof(T));
  }
  static int state_copies(const RmspropConfig& c) {
    return 1 + (c.centered ? 1 : 0) + (c.momentum > 0 ? 1 : 0);
  }
  void save(StateDict& dict, std::string_view prefix) const;
  Status load(const StateDict& dict, std::string_view prefix);

 private:
  ParamStore<T>* store_;
  RmspropConfig cfg_;
  AlignedVector<T> v_, ga_, buf_;
  int64_t t_ = 0;
};

// Global L2 norm of the gradients of one or several stores (accumulated in double, store order).
template <class T>
double grad_norm(const ParamStore<T>& store);
template <class T>
double grad_norm(std::span<ParamStore<T>* const> stores);
// min(1, max_norm / (norm + 1e-6)) as torch.nn.utils.clip_grad_norm_.
double clip_coefficient(double norm, double max_norm);
// Scales gradients in place when their global norm exceeds max_norm; returns the norm before.
template <class T>
double clip_grad_norm(ParamStore<T>& store, double max_norm);
template <class T>
double clip_grad_norm(std::span<ParamStore<T>* const> stores, double max_norm);

}  // namespace mf::nn
