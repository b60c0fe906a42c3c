#include "operators/nn/modules.h"

#include <cmath>

#include "operators/nn/gemm.h"
#include "operators/nn/kernels.h"

namespace mf::nn {

namespace {
Init resolve(Init init, Act act) {
  if (init.kind == InitKind::kOrthogonal || init.kind == InitKind::kXavierUniform ||
      init.kind == InitKind::kXavierNormal)
    if (init.gain == 0.0) init.gain = gain_for(act);
  return init;
}
}  // namespace

// ---------------------------------------------------------------- Linear

template <class T>
Linear<T>::Linear(ParamStore<T>& store, const std::string& name, int in, int out, Init init,
                  rng::StreamKey key, bool bias)
    : in_(in), out_(out) {
  w = store.add(name + ".w", in, out);
  init_tensor<T>(w.value(), init, init_key(key, name + ".w"));
  if (bias) b = store.add(name + ".b", 1, out);
}

template <class T>
Var Linear<T>::forward(Tape<T>& tape, Var x, Act act) const {
  return tape.linear(x, tape.param(w), b.valid() ? tape.param(b) : Var{}, act);
}

template <class T>
void Linear<T>::infer(ConstRef<T> x, MatMap<T> out, Act act) const {
  MF_NN_CHECK(x.cols() == in_ && out.rows() == x.rows() && out.cols() == out_,
              "Linear::infer: shape mismatch");
  GemmEpilogue ep;
  ep.bias = b.valid() ? b.value().data() : nullptr;
  ep.relu = act == Act::kRelu;
  gemm<T>(static_cast<int>(x.rows()), out_, in_, x.data(), x.outerStride(), 1, w.value().data(),
          out_, out.data(), out_, false, ep);
  if (act != Act::kNone && act != Act::kRelu) kernels::apply_act(out.data(), out.size(), act, T(1));
}

// ---------------------------------------------------------------- Mlp

template <class T>
Mlp<T>::Mlp(ParamStore<T>& store, const std::string& name, const MlpConfig& cfg, rng::StreamKey key)
    : cfg_(cfg) {
  int prev = cfg.in;
  for (size_t i = 0; i < cfg.hidden.size(); ++i) {
    layers_.emplace_back(store, name + ".l" + std::to_string(i), prev, cfg.hidden[i],
                         resolve(cfg.hidden_init, cfg.act), key);
    prev = cfg.hidden[i];
  }
  layers_.emplace_back(store, name + ".l" + std::to_string(cfg.hidden.size()), prev, cfg.out,
                       resolve(cfg.out_init, cfg.out_act), key);
}

template <class T>
Var Mlp<T>::forward(Tape<T>& tape, Var x) const {
  for (size_t i = 0; i < layers_.size(); ++i)
    x = layers_[i].forward(tape, x, i + 1 == layers_.size() ? cfg_.out_act : cfg_.act);
  return x;
}

template <class T>
CMatMap<T> Mlp<T>::infer(ConstRef<T> x, Workspace<T>& ws) const {
  const Eigen::Index n = x.rows();
  const T* cur = nullptr;
  int cur_cols = 0;
  for (size_t i = 0; i < layers_.size(); ++i) {
    const Linear<T>& l = layers_[i];
    T* out = ws.get(i & 1, static_cast<size_t>(n) * l.out_dim());
    MatMap<T> y(out, n, l.out_dim());
    Act act = i + 1 == layers_.size() ? cfg_.out_act : cfg_.act;
    if (i == 0)
      l.infer(x, y, act);
    else
      l.infer(CMatMap<T>(cur, n, cur_cols), y, act);
    cur = out;
    cur_cols = l.out_dim();
  }
  return CMatMap<T>(cur, n, cur_cols);
}

// ---------------------------------------------------------------- LayerNorm

template <class T>
LayerNorm<T>::LayerNorm(ParamStore<T>& store, const std::string& name, int dim, T eps)
    : dim_(dim), eps_(eps) {
  gamma = store.add(name + ".gamma", 1, dim);
  gamma.value().setOnes();
  beta = store.add(name + ".beta", 1, dim);
}

template <class T>
Var LayerNorm<T>::forward(Tape<T>& tape, Var x) const {
  return tape.layer_norm(x, tape.param(gamma), tape.param(beta), eps_);
}

template <class T>
void LayerNorm<T>::infer(ConstRef<T> x, MatMap<T> out) const {
  MF_NN_CHECK(x.cols() == dim_ && out.rows() == x.rows() && out.cols() == dim_,
              "LayerNorm::infer: shape mismatch");
  const T* g = gamma.value().data();
  const T* bb = beta.value().data();
  // The tape's layer_norm arithmetic (kernels::layer_norm_row), so infer and forward agree bit
  // for bit.
  for (Eigen::Index r = 0; r < x.rows(); ++r)
    kernels::layer_norm_row(x.data() + r * x.outerStride(), dim_, eps_, g, bb,
                            out.data() + r * out.outerStride(), static_cast<T*>(nullptr));
}

// ---------------------------------------------------------------- Conv1dEncoder

template <class T>
Conv1dEncoder<T>::Conv1dEncoder(ParamStore<T>& store, const std::string& name,
                                const Conv1dEncoderConfig& cfg, rng::StreamKey key)
    : cfg_(cfg) {
  int ch = cfg.in_channels, len = cfg.length;
  for (size_t i = 0; i < cfg.layers.size(); ++i) {
    const Conv1dLayer& l = cfg.layers[i];
    Conv1dShape s{ch, len, l.out_channels, l.kernel, l.stride, l.padding};
    MF_NN_CHECK(s.out_length() > 0, "Conv1dEncoder: layer " + std::to_string(i) + " has no output");
    shapes_.push_back(s);
    std::string pn = name + ".c" + std::to_string(i);
    w_.push_back(store.add(pn + ".w", l.kernel * ch, l.out_channels));
    init_tensor<T>(w_.back().value(), resolve(cfg.init, cfg.act), init_key(key, pn + ".w"));
    b_.push_back(store.add(pn + ".b", 1, l.out_channels));
    ch = l.out_channels;
    len = s.out_length();
  }
  out_dim_ = ch * len;
  if (cfg.out > 0) {
    head_ = Linear<T>(store, name + ".head", out_dim_, cfg.out, resolve(cfg.out_init, cfg.out_act),
                      key);
    out_dim_ = cfg.out;
  }
}

template <class T>
Var Conv1dEncoder<T>::forward(Tape<T>& tape, Var x) const {
  for (size_t i = 0; i < shapes_.size(); ++i)
    x = tape.conv1d(x, tape.param(w_[i]), tape.param(b_[i]), shapes_[i], cfg_.act);
  if (cfg_.out > 0) x = head_.forward(tape, x, cfg_.out_act);
  return x;
}

template <class T>
CMatMap<T> Conv1dEncoder<T>::infer(ConstRef<T> x, Workspace<T>& ws) const {
  const Eigen::Index n = x.rows();
  MF_NN_CHECK(x.cols() == cfg_.in_channels * cfg_.length, "Conv1dEncoder::infer: x shape");
  // Slot 0/1: ping-pong activations, slot 2: im2col matrix.
  const T* cur = nullptr;
  Eigen::Index cur_cols = x.cols();
  for (size_t i = 0; i < shapes_.size(); ++i) {
    const Conv1dShape& s = shapes_[i];
    const int lo = s.out_length(), kc = s.kernel * s.in_channels;
    T* cols = ws.get(2, static_cast<size_t>(n) * lo * kc);
    for (Eigen::Index r = 0; r < n; ++r) {
      for (int o = 0; o < lo; ++o) {
        T* dst = cols + (static_cast<size_t>(r) * lo + o) * kc;
        for (int k = 0; k < s.kernel; ++k) {
          int li = o * s.stride - s.padding + k;
          for (int ch = 0; ch < s.in_channels; ++ch) {
            T v = T(0);
            if (li >= 0 && li < s.length) {
              Eigen::Index f = static_cast<Eigen::Index>(li) * s.in_channels + ch;
              v = i == 0 ? x(r, f) : cur[r * cur_cols + f];
            }
            dst[k * s.in_channels + ch] = v;
          }
        }
      }
    }
    T* out = ws.get(i & 1, static_cast<size_t>(n) * lo * s.out_channels);
    gemm<T>(static_cast<int>(n * lo), s.out_channels, kc, cols, kc, 1, w_[i].value().data(),
            s.out_channels, out, s.out_channels, false);
    kernels::bias_act(out, static_cast<int>(n * lo), s.out_channels, b_[i].value().data(), cfg_.act,
                      T(1));
    cur = out;
    cur_cols = static_cast<Eigen::Index>(lo) * s.out_channels;
  }
  if (cfg_.out > 0) {
    T* out = ws.get(3, static_cast<size_t>(n) * cfg_.out);
    MatMap<T> y(out, n, cfg_.out);
    if (shapes_.empty())
      head_.infer(x, y, cfg_.out_act);
    else
      head_.infer(CMatMap<T>(cur, n, cur_cols), y, cfg_.out_act);
    return CMatMap<T>(out, n, cfg_.out);
  }
  if (shapes_.empty()) {
    T* out = ws.get(0, static_cast<size_t>(n) * x.cols());
    MatMap<T>(out, n, x.cols()) = x;
    return CMatMap<T>(out, n, x.cols());
  }
  return CMatMap<T>(cur, n, cur_cols);
}

// ---------------------------------------------------------------- GruCell

template <class T>
GruCell<T>::GruCell(ParamStore<T>& store, const std::string& name, int in, int hidden,
                    rng::StreamKey key)
    : in_(in), hidden_(hidden) {
  wx = store.add(name + ".wx", in, 3 * hidden);
  wh = store.add(name + ".wh", hidden, 3 * hidden);
  bx = store.add(name + ".bx", 1, 3 * hidden);
  bh = store.add(name + ".bh", 1, 3 * hidden);
  // Orthogonal per gate block, as is common for recurrent weights.
  for (int g = 0; g < 3; ++g) {
    std::string gs = std::to_string(g);
    Mat<T> a(in, hidden), c(hidden, hidden);
    init_tensor<T>(MatMap<T>(a.data(), in, hidden), Init{InitKind::kOrthogonal, 1.0},
                   init_key(key, name + ".wx" + gs));
    init_tensor<T>(MatMap<T>(c.data(), hidden, hidden), Init{InitKind::kOrthogonal, 1.0},
                   init_key(key, name + ".wh" + gs));
    wx.value().middleCols(g * hidden, hidden) = a;
    wh.value().middleCols(g * hidden, hidden) = c;
  }
}

template <class T>
Var GruCell<T>::forward(Tape<T>& tape, Var x, Var h) const {
  const int H = hidden_;
  Var gx = tape.linear(x, tape.param(wx), tape.param(bx));
  Var gh = tape.linear(h, tape.param(wh), tape.param(bh));
  Var r = tape.sigmoid(tape.add(tape.slice_cols(gx, 0, H), tape.slice_cols(gh, 0, H)));
  Var z = tape.sigmoid(tape.add(tape.slice_cols(gx, H, H), tape.slice_cols(gh, H, H)));
  Var n = tape.tanh(
      tape.add(tape.slice_cols(gx, 2 * H, H), tape.mul(r, tape.slice_cols(gh, 2 * H, H))));
  return tape.add(n, tape.mul(z, tape.sub(h, n)));  // n + z (h - n)
}

template <class T>
void GruCell<T>::infer(ConstRef<T> x, ConstRef<T> h, MatMap<T> h_out, Workspace<T>& ws) const {
  const Eigen::Index n = x.rows();
  const int H = hidden_;
  MF_NN_CHECK(
      x.cols() == in_ && h.rows() == n && h.cols() == H && h_out.rows() == n && h_out.cols() == H,
      "GruCell::infer: shape mismatch");
  // The operations of forward(), in its order: the same bits as the tape.
  const int rows = static_cast<int>(n);
  T* gx = ws.get(0, static_cast<size_t>(n) * 3 * H);
  T* gh = ws.get(1, static_cast<size_t>(n) * 3 * H);
  T* rz = ws.get(2, static_cast<size_t>(n) * 2 * H);
  T* ng = ws.get(3, static_cast<size_t>(n) * H);
  GemmEpilogue ex, eh;
  ex.bias = bx.value().data();
  eh.bias = bh.value().data();
  gemm<T>(rows, 3 * H, in_, x.data(), x.outerStride(), 1, wx.value().data(), 3 * H, gx, 3 * H,
          false, ex);
  gemm<T>(rows, 3 * H, H, h.data(), h.outerStride(), 1, wh.value().data(), 3 * H, gh, 3 * H, false,
          eh);
  for (int r = 0; r < rows; ++r)
    for (int j = 0; j < 2 * H; ++j)
      rz[static_cast<size_t>(r) * 2 * H + j] =
          gx[static_cast<size_t>(r) * 3 * H + j] + gh[static_cast<size_t>(r) * 3 * H + j];
  kernels::apply_act(rz, static_cast<size_t>(n) * 2 * H, Act::kSigmoid, T(1));
  for (int r = 0; r < rows; ++r)
    for (int j = 0; j < H; ++j) {
      const size_t o3 = static_cast<size_t>(r) * 3 * H + 2 * H + j;
      ng[static_cast<size_t>(r) * H + j] = gx[o3] + rz[static_cast<size_t>(r) * 2 * H + j] * gh[o3];
    }
  tanh_fixed(ng, ng, static_cast<size_t>(n) * H);
  for (int r = 0; r < rows; ++r)
    for (int j = 0; j < H; ++j) {
      const T nv = ng[static_cast<size_t>(r) * H + j];
      const T zg = rz[static_cast<size_t>(r) * 2 * H + H + j];
      h_out(r, j) = nv + zg * (h(r, j) - nv);
    }
}

template class Linear<float>;
template class Linear<double>;
template class Mlp<float>;
template class Mlp<double>;
template class LayerNorm<float>;
template class LayerNorm<double>;
template class Conv1dEncoder<float>;
template class Conv1dEncoder<double>;
template class GruCell<float>;
template class GruCell<double>;

}  // namespace mf::nn
