// Layers built on the tape, each with a forward-only path for acting that allocates nothing
// after its first call. Parameters are registered in a caller-owned ParamStore under
// "<name>.<param>" and initialised from counter streams keyed by (key, parameter name).
//
// Thread safety: forward()/infer(x, workspace) only read parameters, so several threads may
// act with one module as long as each uses its own tape or workspace. infer(x) without a
// workspace uses the module's own and is single-threaded.
#pragma once

#include <string>
#include <vector>

#include "operators/nn/init.h"
#include "operators/nn/params.h"
#include "operators/nn/tape.h"

namespace mf::nn {

// Scratch memory of a forward-only pass: grow-only buffers, reused across calls.
template <class T>
struct Workspace {
  std::vector<Buffer<T>> bufs;
  T* get(size_t slot, size_t n) {
    if (bufs.size() <= slot) bufs.resize(slot + 1);
    return bufs[slot].ensure(n);
  }
};

template <class T>
class Linear {
 public:
  Linear() = default;
  Linear(ParamStore<T>& store, const std::string& name, int in, int out, Init init,
         rng::StreamKey key, bool bias = true);
  // The tensors the constructor adds, into a count (memory estimates before building).
  static void count(ParamCount<T>& c, int64_t in, int64_t out, bool bias = true) {
    c.add(in, out);
    if (bias) c.add(1, out);
  }
  Var forward(Tape<T>& tape, Var x, Act act = Act::kNone) const;
  // out = act(x w + b); out must be x.rows() x out_dim(). No allocation.
  void infer(ConstRef<T> x, MatMap<T> out, Act act = Act::kNone) const;
  int in_dim() const { return in_; }
  int out_dim() const { return out_; }

  Param<T> w;  // in x out
  Param<T> b;  // 1 x out (invalid without bias)

 private:
  int in_ = 0, out_ = 0;
};

struct MlpConfig {
  int in = 0;
  std::vector<int> hidden;
  int out = 0;
  Act act = Act::kRelu;
  Act out_act = Act::kNone;
  Init hidden_init{InitKind::kOrthogonal, 0.0};  // gain 0 = gain_for(act)
  Init out_init{InitKind::kOrthogonal, 1.0};
};

template <class T>
class Mlp {
 public:
  Mlp() = default;
  Mlp(ParamStore<T>& store, const std::string& name, const MlpConfig& cfg, rng::StreamKey key);
  static void count(ParamCount<T>& c, const MlpConfig& cfg) {
    int64_t prev = cfg.in;
    for (int h : cfg.hidden) {
      Linear<T>::count(c, prev, h);
      prev = h;
    }
    Linear<T>::count(c, prev, cfg.out);
  }
  Var forward(Tape<T>& tape, Var x) const;
  // Forward-only pass; the result lives in ws and stays valid until ws is used again.
  CMatMap<T> infer(ConstRef<T> x, Workspace<T>& ws) const;
  CMatMap<T> infer(ConstRef<T> x) { return infer(x, ws_); }
  const MlpConfig& config() const { return cfg_; }
  const std::vector<Linear<T>>& layers() const { return layers_; }

 private:
  MlpConfig cfg_;
  std::vector<Linear<T>> layers_;
  Workspace<T> ws_;
};

template <class T>
class LayerNorm {
 public:
  LayerNorm() = default;
  LayerNorm(ParamStore<T>& store, const std::string& name, int dim, T eps = T(1e-5));
  static void count(ParamCount<T>& c, int64_t dim) {
    c.add(1, dim);
    c.add(1, dim);
  }
  Var forward(Tape<T>& tape, Var x) const;
  void infer(ConstRef<T> x, MatMap<T> out) const;
  Param<T> gamma, beta;

 private:
  int dim_ = 0;
  T eps_ = T(1e-5);
};

struct Conv1dLayer {
  int out_channels = 1;
  int kernel = 3;
  int stride = 1;
  int padding = 0;
};

// Convolutions over a channels-last feature vector (feature = position * channels + channel),
// each followed by act, then an optional linear head (out > 0) with out_act.
struct Conv1dEncoderConfig {
  int in_channels = 1;
  int length = 0;
  std::vector<Conv1dLayer> layers;
  Act act = Act::kRelu;
  int out = 0;
  Act out_act = Act::kNone;
  Init init{InitKind::kOrthogonal, 0.0};  // gain 0 = gain_for(act)
  Init out_init{InitKind::kOrthogonal, 1.0};
};

template <class T>
class Conv1dEncoder {
 public:
  Conv1dEncoder() = default;
  Conv1dEncoder(ParamStore<T>& store, const std::string& name, const Conv1dEncoderConfig& cfg,
                rng::StreamKey key);
  Var forward(Tape<T>& tape, Var x) const;
  CMatMap<T> infer(ConstRef<T> x, Workspace<T>& ws) const;
  CMatMap<T> infer(ConstRef<T> x) { return infer(x, ws_); }
  int out_dim() const { return out_dim_; }
  const std::vector<Conv1dShape>& shapes() const { return shapes_; }

 private:
  Conv1dEncoderConfig cfg_;
  std::vector<Conv1dShape> shapes_;
  std::vector<Param<T>> w_, b_;
  Linear<T> head_;
  int out_dim_ = 0;
  Workspace<T> ws_;
};

// PyTorch GRUCell: r = s(x Wr + bxr + h Ur + bhr), z = s(...), n = tanh(x Wn + bxn + r*(h Un +
// bhn)), h' = (1 - z) * n + z * h. Gates packed [r | z | n] along columns.
template <class T>
class GruCell {
 public:
  GruCell() = default;
  GruCell(ParamStore<T>& store, const std::string& name, int in, int hidden, rng::StreamKey key);
  static void count(ParamCount<T>& c, int64_t in, int64_t hidden) {
    c.add(in, 3 * hidden);
    c.add(hidden, 3 * hidden);
    c.add(1, 3 * hidden);
    c.add(1, 3 * hidden);
  }
  Var forward(Tape<T>& tape, Var x, Var h) const;
  // h_out = cell(x, h); h_out may not alias h. No allocation after the first call with ws.
  void infer(ConstRef<T> x, ConstRef<T> h, MatMap<T> h_out, Workspace<T>& ws) const;
  int hidden() const { return hidden_; }
  Param<T> wx, wh, bx, bh;  // in x 3H, H x 3H, 1 x 3H, 1 x 3H

 private:
  int in_ = 0, hidden_ = 0;
};

}  // namespace mf::nn
