#include "operators/nn/tape.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "base/portable_math.h"
#include "operators/nn/fixed_order.h"
#include "operators/nn/gemm.h"
#include "operators/nn/kernels.h"

namespace mf::nn {
namespace {

// memcpy of `n` values; an empty tensor's buffer may be null, which memcpy must never be given,
// even for zero bytes (issue 13 row 19: UBSan's nonnull-attribute report).
template <class T>
void copy_values(T* dst, const T* src, size_t n) {
  if (n > 0) std::memcpy(dst, src, n * sizeof(T));
}

}  // namespace

template <class T>
struct Tape<T>::Node {
  Op op = Op::kInput;
  int32_t in[3] = {-1, -1, -1};
  int rows = 0;
  int cols = 0;
  bool needs_grad = false;
  bool grad_set = false;
  T* val = nullptr;
  T* grad = nullptr;
  T s0 = 0;
  T s1 = 0;
  int i0 = 0;
  int i1 = 0;
  Act act = Act::kNone;
  Conv1dShape conv;
  const ParamStore<T>* store = nullptr;
  size_t offset = 0;
  Buffer<T> vbuf, gbuf, aux, aux2, gbuf2;  // gbuf2: backward scratch
  std::vector<int32_t> idx;
  std::vector<int32_t> inputs;

  size_t size() const { return static_cast<size_t>(rows) * static_cast<size_t>(cols); }
  MatMap<T> v() { return MatMap<T>(val, rows, cols); }
  MatMap<T> g() { return MatMap<T>(grad, rows, cols); }
};

namespace {
using kernels::act_backward;
using kernels::apply_act;
using kernels::bias_act;
using kernels::col_sums;

template <class T>
using Arr = Eigen::Map<Eigen::Array<T, Eigen::Dynamic, 1>>;

// Assigns the first contribution to a node's gradient, adds the later ones.
template <class N, class E>
void acc(N& n, const E& e) {
  auto g = n.g();
  if (n.grad_set) {
    g.noalias() += e;
  } else {
    g.noalias() = e;
    n.grad_set = true;
  }
}

// The same for a whole gradient passed on unchanged (add, bias, residual paths): a copy or one
// dispatched add, not an Eigen loop of the build's vector width.
template <class N, class T>
void acc(N& n, const MatMap<T>& e) {
  eigen_assert(static_cast<size_t>(e.size()) == n.size());
  if (n.grad_set) {
    kernels::add_into(n.grad, e.data(), n.size());
  } else {
    std::memcpy(n.grad, e.data(), n.size() * sizeof(T));
    n.grad_set = true;
  }
}

// Gradient map of n, zeroed if this is its first contribution (for scattered updates).
template <class N>
auto zeroed(N& n) {
  auto g = n.g();
  if (!n.grad_set) {
    g.setZero();
    n.grad_set = true;
  }
  return g;
}

// Masked softmax of a rows x cols block (row-major): p (0 where forbidden) and logp (-inf where
// forbidden; may be null). m may be null; a row whose mask forbids everything is unmasked. The
// exps and the logs of the row sums run as whole passes over chunks of rows (one dispatched
// call each, not one per row); every value is the same as a row at a time would give.
template <class T>
void masked_softmax_rows(const T* x, const T* m, int rows, int cols, T* p, T* logp) {
  constexpr int kRows = 64;
  const T* mrow[kRows];
  T mx[kRows], sum[kRows], ls[kRows];
  for (int r0 = 0; r0 < rows; r0 += kRows) {
    const int nr = std::min(kRows, rows - r0);
    for (int k = 0; k < nr; ++k) {
      const size_t o = static_cast<size_t>(r0 + k) * cols;
      const T* mr = m ? m + o : nullptr;
      bool any = false;
      if (mr)
        for (int c = 0; c < cols; ++c) any |= mr[c] != T(0);
      mrow[k] = any ? mr : nullptr;
      T v = -std::numeric_limits<T>::infinity();
      for (int c = 0; c < cols; ++c)
        if (!mrow[k] || mrow[k][c] != T(0)) v = std::max(v, x[o + c]);
      mx[k] = v;
      for (int c = 0; c < cols; ++c) p[o + c] = x[o + c] - v;
    }
    const size_t o0 = static_cast<size_t>(r0) * cols;
    exp_fixed(p + o0, p + o0, static_cast<size_t>(nr) * cols);
    for (int k = 0; k < nr; ++k) {
      T* pr = p + o0 + static_cast<size_t>(k) * cols;
      T s = 0;
      for (int c = 0; c < cols; ++c) {
        if (mrow[k] && mrow[k][c] == T(0)) pr[c] = T(0);
        s += pr[c];
      }
      sum[k] = s;
    }
    if (logp) log_fixed(sum, ls, static_cast<size_t>(nr));
    for (int k = 0; k < nr; ++k) {
      const size_t o = o0 + static_cast<size_t>(k) * cols;
      const T inv = T(1) / sum[k];
      for (int c = 0; c < cols; ++c) {
        const bool ok = !mrow[k] || mrow[k][c] != T(0);
        p[o + c] *= inv;
        if (logp) logp[o + c] = ok ? x[o + c] - mx[k] - ls[k] : -std::numeric_limits<T>::infinity();
      }
    }
  }
}

// C (M x N, row-major) (+)= A' B' with A'(i, p) = A[i * sai + p * sap] and
// B'(p, j) = B[p * sbp + j * sbj]; B' is copied to row-major scratch when it is not already.
template <class T>
void mm(int M, int N, int K, const T* A, std::ptrdiff_t sai, std::ptrdiff_t sap, const T* B,
        std::ptrdiff_t sbp, std::ptrdiff_t sbj, T* C, bool accumulate, Buffer<T>& scratch) {
  if (sbj != 1 || sbp != N) {
    T* bt = scratch.ensure(static_cast<size_t>(K) * N);
    for (int p = 0; p < K; ++p)
      for (int j = 0; j < N; ++j) bt[static_cast<size_t>(p) * N + j] = B[p * sbp + j * sbj];
    B = bt;
  }
  gemm<T>(M, N, K, A, sai, sap, B, N, C, N, accumulate);
}

// Unmasked row softmax of an N x C block with one vectorised exp pass: p = softmax rows,
// lse[r] = log-sum-exp of row r.
template <class T>
void softmax_rows(const T* x, int N, int C, T* p, T* lse) {
  for (int r = 0; r < N; ++r) {
    const T* xr = x + static_cast<size_t>(r) * C;
    T* pr = p + static_cast<size_t>(r) * C;
    T mx = -std::numeric_limits<T>::infinity();
    for (int c = 0; c < C; ++c) mx = std::max(mx, xr[c]);
    for (int c = 0; c < C; ++c) pr[c] = xr[c] - mx;
  }
  exp_fixed(p, p, static_cast<size_t>(N) * C);
  for (int r = 0; r < N; ++r) {
    T* pr = p + static_cast<size_t>(r) * C;
    T sum = 0;
    for (int c = 0; c < C; ++c) sum += pr[c];
    const T inv = T(1) / sum;
    for (int c = 0; c < C; ++c) pr[c] *= inv;
    lse[r] = sum;
  }
  log_fixed(lse, lse, static_cast<size_t>(N));  // one pass over the rows' sums
  for (int r = 0; r < N; ++r) {
    const T* xr = x + static_cast<size_t>(r) * C;
    T mx = -std::numeric_limits<T>::infinity();
    for (int c = 0; c < C; ++c) mx = std::max(mx, xr[c]);
    lse[r] = mx + lse[r];
  }
}

}  // namespace

template <class T>
Tape<T>::Tape(size_t reserve_nodes) {
  nodes_.reserve(reserve_nodes);
}

template <class T>
Tape<T>::~Tape() {
  for (Node* n : nodes_) delete n;
}

template <class T>
void Tape<T>::reset() {
  count_ = 0;
}

template <class T>
typename Tape<T>::Node& Tape<T>::push(Op op, int rows, int cols, std::initializer_list<Var> in) {
  if (count_ == nodes_.size()) nodes_.push_back(new Node());
  Node& n = *nodes_[count_++];
  n.op = op;
  n.rows = rows;
  n.cols = cols;
  n.needs_grad = false;
  n.grad_set = false;
  n.store = nullptr;
  n.grad = nullptr;
  n.act = Act::kNone;
  n.inputs.clear();
  int k = 0;
  for (Var v : in) {
    n.in[k++] = v.id;
    if (v.valid()) n.needs_grad |= node(v).needs_grad;
  }
  for (; k < 3; ++k) n.in[k] = -1;
  n.val = n.vbuf.ensure(n.size());
  return n;
}

template <class T>
Var Tape<T>::var_of(const Node& n) const {
  (void)n;
  return Var{static_cast<int32_t>(count_ - 1)};
}

template <class T>
MatMap<T> Tape<T>::value(Var v) {
  return node(v).v();
}

template <class T>
CMatMap<T> Tape<T>::value(Var v) const {
  const Node& n = node(v);
  return CMatMap<T>(n.val, n.rows, n.cols);
}

template <class T>
int Tape<T>::rows(Var v) const {
  return node(v).rows;
}
template <class T>
int Tape<T>::cols(Var v) const {
  return node(v).cols;
}
template <class T>
T Tape<T>::scalar(Var v) const {
  return node(v).val[0];
}

template <class T>
MatMap<T> Tape<T>::grad(Var v) {
  Node& n = node(v);
  if (!n.grad_set || !n.grad) {
    n.grad = n.gbuf.ensure(n.size());
    n.g().setZero();
    n.grad_set = true;
  }
  return n.g();
}

// ---------------------------------------------------------------- leaves

template <class T>
Var Tape<T>::input(ConstRef<T> x) {
  Node& n = push(Op::kInput, static_cast<int>(x.rows()), static_cast<int>(x.cols()), {});
  n.v() = x;
  return var_of(n);
}

template <class T>
Var Tape<T>::view(const T* data, int rows, int cols) {
  MF_NN_CHECK(rows >= 0 && cols >= 0 && (data || rows * cols == 0), "view: bad matrix");
  Node& n = push(Op::kInput, rows, cols, {});
  n.val = const_cast<T*>(data);  // never written: input nodes have no backward
  return var_of(n);
}

template <class T>
Var Tape<T>::leaf(ConstRef<T> x) {
  Node& n = push(Op::kLeaf, static_cast<int>(x.rows()), static_cast<int>(x.cols()), {});
  n.v() = x;
  n.needs_grad = true;
  return var_of(n);
}

template <class T>
Var Tape<T>::param(const Param<T>& p) {
  MF_NN_CHECK(p.valid(), "param(): invalid parameter handle");
  Node& n = push(Op::kParam, p.rows(), p.cols(), {});
  n.val = p.store->values() + p.offset();
  n.store = p.store;
  n.offset = p.offset();
  n.needs_grad = true;
  return var_of(n);
}

template <class T>
Var Tape<T>::detach(Var x) {
  const Node& a = node(x);
  Node& n = push(Op::kDetach, a.rows, a.cols, {});
  n.v() = CMatMap<T>(a.val, a.rows, a.cols);
  return var_of(n);
}

// ---------------------------------------------------------------- linear algebra

template <class T>
Var Tape<T>::matmul(Var a, Var b, bool ta, bool tb) {
  const Node& A = node(a);
  const Node& B = node(b);
  int m = ta ? A.cols : A.rows, ka = ta ? A.rows : A.cols;
  int kb = tb ? B.cols : B.rows, nn = tb ? B.rows : B.cols;
  MF_NN_CHECK(ka == kb, "matmul: inner dimensions differ");
  Node& n = push(Op::kMatmul, m, nn, {a, b});
  n.i0 = ta;
  n.i1 = tb;
  const std::ptrdiff_t ac = A.cols, bc = B.cols;
  mm<T>(m, nn, ka, node(a).val, ta ? 1 : ac, ta ? ac : 1, node(b).val, tb ? 1 : bc, tb ? bc : 1,
        n.val, false, n.aux);
  return var_of(n);
}

template <class T>
Var Tape<T>::add_bias(Var x, Var bias) {
  const Node& X = node(x);
  const Node& B = node(bias);
  MF_NN_CHECK(B.rows == 1 && B.cols == X.cols, "add_bias: bias must be 1 x cols");
  Node& n = push(Op::kAddBias, X.rows, X.cols, {x, bias});
  copy_values(n.val, X.val, n.size());
  bias_act(n.val, n.rows, n.cols, node(bias).val, Act::kNone, T(1));
  return var_of(n);
}

template <class T>
Var Tape<T>::linear(Var x, Var w, Var b, Act act) {
  const Node& X = node(x);
  const Node& W = node(w);
  MF_NN_CHECK(X.cols == W.rows, "linear: x cols must equal w rows");
  if (b.valid())
    MF_NN_CHECK(node(b).rows == 1 && node(b).cols == W.cols, "linear: bias must be 1 x out");
  Node& n = push(Op::kLinear, X.rows, W.cols, {x, w, b});
  n.act = act;
  // One pass: product, bias and ReLU in the GEMM's store; other activations in a second pass.
  GemmEpilogue ep;
  ep.bias = b.valid() ? node(b).val : nullptr;
  ep.relu = act == Act::kRelu;
  gemm<T>(X.rows, W.cols, X.cols, node(x).val, X.cols, 1, node(w).val, W.cols, n.val, n.cols, false,
          ep);
  if (act != Act::kNone && act != Act::kRelu) apply_act(n.val, n.size(), act, T(1));
  return var_of(n);
}

template <class T>
Var Tape<T>::conv1d(Var x, Var w, Var b, const Conv1dShape& s, Act act) {
  const Node& X = node(x);
  const Node& W = node(w);
  const int lo = s.out_length();
  MF_NN_CHECK(s.kernel > 0 && s.stride > 0 && s.padding >= 0 && lo > 0, "conv1d: bad geometry");
  MF_NN_CHECK(X.cols == s.length * s.in_channels, "conv1d: x cols must be length*in_channels");
  MF_NN_CHECK(W.rows == s.kernel * s.in_channels && W.cols == s.out_channels,
              "conv1d: w must be (kernel*in_channels) x out_channels");
  if (b.valid())
    MF_NN_CHECK(node(b).rows == 1 && node(b).cols == s.out_channels,
                "conv1d: bias must be 1 x out_channels");
  Node& n = push(Op::kConv1d, X.rows, lo * s.out_channels, {x, w, b});
  n.conv = s;
  n.act = act;
  const int kc = s.kernel * s.in_channels;
  const size_t crow = static_cast<size_t>(X.rows) * lo;
  T* cols = n.aux.ensure(crow * kc);
  const T* xv = node(x).val;
  for (int i = 0; i < X.rows; ++i) {
    const T* xr = xv + static_cast<size_t>(i) * X.cols;
    for (int o = 0; o < lo; ++o) {
      T* dst = cols + (static_cast<size_t>(i) * lo + o) * kc;
      for (int k = 0; k < s.kernel; ++k) {
        int li = o * s.stride - s.padding + k;
        T* d = dst + k * s.in_channels;
        if (li >= 0 && li < s.length)
          std::memcpy(d, xr + static_cast<size_t>(li) * s.in_channels, s.in_channels * sizeof(T));
        else
          std::fill(d, d + s.in_channels, T(0));
      }
    }
  }
  GemmEpilogue ep;
  ep.bias = b.valid() ? node(b).val : nullptr;
  ep.relu = act == Act::kRelu;
  gemm<T>(static_cast<int>(crow), s.out_channels, kc, cols, kc, 1, node(w).val, s.out_channels,
          n.val, s.out_channels, false, ep);
  if (act != Act::kNone && act != Act::kRelu) apply_act(n.val, n.size(), act, T(1));
  return var_of(n);
}

template <class T>
Var Tape<T>::layer_norm(Var x, Var gamma, Var beta, T eps) {
  const Node& X = node(x);
  if (gamma.valid())
    MF_NN_CHECK(node(gamma).rows == 1 && node(gamma).cols == X.cols, "layer_norm: gamma 1 x C");
  if (beta.valid())
    MF_NN_CHECK(node(beta).rows == 1 && node(beta).cols == X.cols, "layer_norm: beta 1 x C");
  Node& n = push(Op::kLayerNorm, X.rows, X.cols, {x, gamma, beta});
  const int C = n.cols;
  T* xhat = n.aux.ensure(n.size());
  T* rstd = n.aux2.ensure(static_cast<size_t>(n.rows));
  const T* xv = node(x).val;
  const T* gv = gamma.valid() ? node(gamma).val : nullptr;
  const T* bv = beta.valid() ? node(beta).val : nullptr;
  for (int r = 0; r < n.rows; ++r) {
    const size_t off = static_cast<size_t>(r) * C;
    rstd[r] = kernels::layer_norm_row(xv + off, C, eps, gv, bv, n.val + off, xhat + off);
  }
  return var_of(n);
}

// ---------------------------------------------------------------- activations

template <class T>
Var Tape<T>::activation(Var x, Act act, T alpha) {
  const Node& X = node(x);
  Node& n = push(Op::kAct, X.rows, X.cols, {x});
  n.act = act;
  n.s0 = alpha;
  copy_values(n.val, node(x).val, n.size());
  apply_act(n.val, n.size(), act, alpha);
  return var_of(n);
}

template <class T>
Var Tape<T>::softmax(Var x, Var mask) {
  const Node& X = node(x);
  if (mask.valid())
    MF_NN_CHECK(node(mask).rows == X.rows && node(mask).cols == X.cols, "softmax: mask shape");
  Node& n = push(Op::kSoftmax, X.rows, X.cols, {x, mask});
  const T* m = mask.valid() ? node(mask).val : nullptr;
  masked_softmax_rows<T>(node(x).val, m, n.rows, n.cols, n.val, nullptr);
  return var_of(n);
}

template <class T>
Var Tape<T>::log_softmax(Var x, Var mask) {
  const Node& X = node(x);
  if (mask.valid())
    MF_NN_CHECK(node(mask).rows == X.rows && node(mask).cols == X.cols, "log_softmax: mask shape");
  Node& n = push(Op::kLogSoftmax, X.rows, X.cols, {x, mask});
  T* p = n.aux.ensure(n.size());
  const T* m = mask.valid() ? node(mask).val : nullptr;
  masked_softmax_rows<T>(node(x).val, m, n.rows, n.cols, p, n.val);
  return var_of(n);
}

// ---------------------------------------------------------------- shape

template <class T>
Var Tape<T>::concat_cols(std::initializer_list<Var> parts) {
  return concat_cols(std::span<const Var>(parts.begin(), parts.size()));
}

template <class T>
Var Tape<T>::concat_cols(std::span<const Var> parts) {
  MF_NN_CHECK(!parts.empty(), "concat_cols: no inputs");
  int rows = node(parts[0]).rows, cols = 0;
  for (Var p : parts) {
    MF_NN_CHECK(node(p).rows == rows, "concat_cols: row counts differ");
    cols += node(p).cols;
  }
  Node& n = push(Op::kConcat, rows, cols, {});
  int off = 0;
  for (Var p : parts) {
    n.inputs.push_back(p.id);
    const Node& P = node(p);
    n.needs_grad |= P.needs_grad;
    n.v().middleCols(off, P.cols) = CMatMap<T>(P.val, P.rows, P.cols);
    off += P.cols;
  }
  return var_of(n);
}

template <class T>
Var Tape<T>::slice_cols(Var x, int begin, int width) {
  const Node& X = node(x);
  MF_NN_CHECK(begin >= 0 && width >= 0 && begin + width <= X.cols, "slice_cols: out of range");
  Node& n = push(Op::kSlice, X.rows, width, {x});
  n.i0 = begin;
  n.v() = CMatMap<T>(node(x).val, X.rows, X.cols).middleCols(begin, width);
  return var_of(n);
}

template <class T>
Var Tape<T>::gather_rows(Var x, std::span<const int32_t> rows) {
  const Node& X = node(x);
  for (int32_t r : rows) MF_NN_CHECK(r >= 0 && r < X.rows, "gather_rows: index out of range");
  Node& n = push(Op::kGather, static_cast<int>(rows.size()), X.cols, {x});
  n.idx.assign(rows.begin(), rows.end());
  const T* xv = node(x).val;
  for (int i = 0; i < n.rows; ++i)
    copy_values(n.val + static_cast<size_t>(i) * n.cols,
                xv + static_cast<size_t>(n.idx[i]) * n.cols, static_cast<size_t>(n.cols));
  return var_of(n);
}

template <class T>
Var Tape<T>::scatter_add_rows(Var x, std::span<const int32_t> rows, int out_rows) {
  const Node& X = node(x);
  MF_NN_CHECK(static_cast<int>(rows.size()) == X.rows, "scatter_add_rows: one index per row");
  for (int32_t r : rows)
    MF_NN_CHECK(r >= 0 && r < out_rows, "scatter_add_rows: index out of range");
  Node& n = push(Op::kScatterAdd, out_rows, X.cols, {x});
  n.idx.assign(rows.begin(), rows.end());
  n.v().setZero();
  kernels::scatter_add_rows(n.val, node(x).val, n.idx.data(), X.rows, n.cols);
  return var_of(n);
}

template <class T>
Var Tape<T>::select_cols(Var x, std::span<const int32_t> cols) {
  const Node& X = node(x);
  MF_NN_CHECK(static_cast<int>(cols.size()) == X.rows, "select_cols: one index per row");
  for (int32_t c : cols) MF_NN_CHECK(c >= 0 && c < X.cols, "select_cols: index out of range");
  Node& n = push(Op::kSelectCols, X.rows, 1, {x});
  n.idx.assign(cols.begin(), cols.end());
  const T* xv = node(x).val;
  for (int i = 0; i < n.rows; ++i) n.val[i] = xv[static_cast<size_t>(i) * X.cols + n.idx[i]];
  return var_of(n);
}

template <class T>
Var Tape<T>::segment_sum(Var x, std::span<const int32_t> segment, int segments) {
  return scatter_add_rows(x, segment, segments);
}

template <class T>
Var Tape<T>::segment_mean(Var x, std::span<const int32_t> segment, int segments) {
  const Node& X = node(x);
  MF_NN_CHECK(static_cast<int>(segment.size()) == X.rows, "segment_mean: one segment per row");
  for (int32_t r : segment)
    MF_NN_CHECK(r >= 0 && r < segments, "segment_mean: segment out of range");
  Node& n = push(Op::kSegMean, segments, X.cols, {x});
  n.idx.assign(segment.begin(), segment.end());
  T* cnt = n.aux.ensure(static_cast<size_t>(segments));
  std::fill(cnt, cnt + segments, T(0));
  n.v().setZero();
  for (int e = 0; e < X.rows; ++e) cnt[n.idx[e]] += T(1);
  kernels::scatter_add_rows(n.val, node(x).val, n.idx.data(), X.rows, n.cols);
  for (int s = 0; s < segments; ++s)
    cnt[s] = cnt[s] > T(0) ? T(1) / cnt[s] : T(0);  // store the inverse count
  kernels::scale_rows(n.val, cnt, segments, n.cols);
  return var_of(n);
}

template <class T>
Var Tape<T>::segment_softmax(Var x, std::span<const int32_t> segment, int segments) {
  const Node& X = node(x);
  MF_NN_CHECK(static_cast<int>(segment.size()) == X.rows, "segment_softmax: one segment per row");
  for (int32_t r : segment)
    MF_NN_CHECK(r >= 0 && r < segments, "segment_softmax: segment out of range");
  Node& n = push(Op::kSegSoftmax, X.rows, X.cols, {x});
  n.i0 = segments;
  n.idx.assign(segment.begin(), segment.end());
  const int C = n.cols;
  const size_t sc = static_cast<size_t>(segments) * C;
  T* mx = n.aux.ensure(sc);
  T* sm = n.aux2.ensure(sc);
  std::fill(mx, mx + sc, -std::numeric_limits<T>::infinity());
  std::fill(sm, sm + sc, T(0));
  const T* xv = node(x).val;
  for (int e = 0; e < n.rows; ++e) {
    T* m = mx + static_cast<size_t>(n.idx[e]) * C;
    const T* xr = xv + static_cast<size_t>(e) * C;
    for (int c = 0; c < C; ++c) m[c] = std::max(m[c], xr[c]);
  }
  for (int e = 0; e < n.rows; ++e) {
    size_t so = static_cast<size_t>(n.idx[e]) * C;
    const T* xr = xv + static_cast<size_t>(e) * C;
    T* yr = n.val + static_cast<size_t>(e) * C;
    for (int c = 0; c < C; ++c) yr[c] = xr[c] - mx[so + c];
  }
  exp_fixed(n.val, n.val, n.size());
  for (int e = 0; e < n.rows; ++e) {
    size_t so = static_cast<size_t>(n.idx[e]) * C;
    const T* yr = n.val + static_cast<size_t>(e) * C;
    for (int c = 0; c < C; ++c) sm[so + c] += yr[c];
  }
  for (int e = 0; e < n.rows; ++e) {
    size_t so = static_cast<size_t>(n.idx[e]) * C;
    T* yr = n.val + static_cast<size_t>(e) * C;
    for (int c = 0; c < C; ++c) yr[c] /= sm[so + c];
  }
  return var_of(n);
}

// ---------------------------------------------------------------- elementwise

template <class T>
Var Tape<T>::binary(Op op, Var a, Var b) {
  const Node& A = node(a);
  const Node& B = node(b);
  MF_NN_CHECK(A.rows == B.rows && A.cols == B.cols, "elementwise op: shapes differ");
  Node& n = push(op, A.rows, A.cols, {a, b});
  const T* av = node(a).val;
  const T* bv = node(b).val;
  T* y = n.val;
  const size_t sz = n.size();
  switch (op) {
    case Op::kAdd:
      for (size_t i = 0; i < sz; ++i) y[i] = av[i] + bv[i];
      break;
    case Op::kSub:
      for (size_t i = 0; i < sz; ++i) y[i] = av[i] - bv[i];
      break;
    case Op::kMul:
      for (size_t i = 0; i < sz; ++i) y[i] = av[i] * bv[i];
      break;
    case Op::kMin:
      for (size_t i = 0; i < sz; ++i) y[i] = av[i] <= bv[i] ? av[i] : bv[i];
      break;
    case Op::kMax:
      for (size_t i = 0; i < sz; ++i) y[i] = av[i] >= bv[i] ? av[i] : bv[i];
      break;
    default:
      break;
  }
  return var_of(n);
}

template <class T>
Var Tape<T>::add(Var a, Var b) {
  return binary(Op::kAdd, a, b);
}
template <class T>
Var Tape<T>::sub(Var a, Var b) {
  return binary(Op::kSub, a, b);
}
template <class T>
Var Tape<T>::mul(Var a, Var b) {
  return binary(Op::kMul, a, b);
}
template <class T>
Var Tape<T>::minimum(Var a, Var b) {
  return binary(Op::kMin, a, b);
}
template <class T>
Var Tape<T>::maximum(Var a, Var b) {
  return binary(Op::kMax, a, b);
}

template <class T>
Var Tape<T>::mul_col(Var x, Var c) {
  const Node& X = node(x);
  MF_NN_CHECK(node(c).rows == X.rows && node(c).cols == 1, "mul_col: c must be N x 1");
  Node& n = push(Op::kMulCol, X.rows, X.cols, {x, c});
  const T* xv = node(x).val;
  const T* cv = node(c).val;
  for (int r = 0; r < n.rows; ++r)
    for (int j = 0; j < n.cols; ++j) {
      size_t o = static_cast<size_t>(r) * n.cols + j;
      n.val[o] = xv[o] * cv[r];
    }
  return var_of(n);
}

template <class T>
Var Tape<T>::unary(Op op, Var x) {
  const Node& X = node(x);
  Node& n = push(op, X.rows, X.cols, {x});
  return var_of(n);
}

template <class T>
Var Tape<T>::scale(Var x, T s) {
  Var v = unary(Op::kScale, x);
  Node& n = node(v);
  n.s0 = s;
  n.v() = CMatMap<T>(node(x).val, n.rows, n.cols) * s;
  return v;
}

template <class T>
Var Tape<T>::add_scalar(Var x, T s) {
  Var v = unary(Op::kAddScalar, x);
  Node& n = node(v);
  n.v().array() = CMatMap<T>(node(x).val, n.rows, n.cols).array() + s;
  return v;
}

template <class T>
Var Tape<T>::exp(Var x) {
  Var v = unary(Op::kExp, x);
  Node& n = node(v);
  exp_fixed(node(x).val, n.val, n.size());
  return v;
}

template <class T>
Var Tape<T>::log(Var x) {
  Var v = unary(Op::kLog, x);
  Node& n = node(v);
  log_fixed(node(x).val, n.val, n.size());
  return v;
}

template <class T>
Var Tape<T>::clamp(Var x, T lo, T hi) {
  MF_NN_CHECK(lo <= hi, "clamp: lo > hi");
  Var v = unary(Op::kClamp, x);
  Node& n = node(v);
  n.s0 = lo;
  n.s1 = hi;
  n.v().array() = CMatMap<T>(node(x).val, n.rows, n.cols).array().max(lo).min(hi);
  return v;
}

// ---------------------------------------------------------------- reductions and losses

template <class T>
Var Tape<T>::sum(Var x) {
  Node& n = push(Op::kSum, 1, 1, {x});
  n.val[0] = sum_fixed(node(x).val, node(x).size());
  return var_of(n);
}

template <class T>
Var Tape<T>::mean(Var x) {
  Node& n = push(Op::kMean, 1, 1, {x});
  const size_t sz = node(x).size();
  n.val[0] = sz ? sum_fixed(node(x).val, sz) / T(sz) : T(0);
  return var_of(n);
}

template <class T>
Var Tape<T>::sum_rows(Var x) {
  const Node& X = node(x);
  Node& n = push(Op::kSumRows, 1, X.cols, {x});
  col_sums(node(x).val, X.rows, X.cols, n.val, false);
  return var_of(n);
}

template <class T>
Var Tape<T>::sum_cols(Var x) {
  const Node& X = node(x);
  Node& n = push(Op::kSumCols, X.rows, 1, {x});
  for (int r = 0; r < X.rows; ++r)
    n.val[r] =
        sum_fixed(node(x).val + static_cast<size_t>(r) * X.cols, static_cast<size_t>(X.cols));
  return var_of(n);
}

template <class T>
Var Tape<T>::mse_loss(Var pred, Var target) {
  MF_NN_CHECK(rows(pred) == rows(target) && cols(pred) == cols(target), "mse_loss: shapes differ");
  Node& n = push(Op::kMse, 1, 1, {pred, target});
  const size_t sz = node(pred).size();
  n.val[0] = sz ? sum_sq_diff_fixed(node(pred).val, node(target).val, sz) / T(sz) : T(0);
  return var_of(n);
}

template <class T>
Var Tape<T>::huber_loss(Var pred, Var target, T delta) {
  MF_NN_CHECK(rows(pred) == rows(target) && cols(pred) == cols(target),
              "huber_loss: shapes differ");
  MF_NN_CHECK(delta > T(0), "huber_loss: delta must be positive");
  Node& n = push(Op::kHuber, 1, 1, {pred, target});
  n.s0 = delta;
  const size_t sz = node(pred).size();
  const T* p = node(pred).val;
  const T* t = node(target).val;
  T s = 0;
  for (size_t i = 0; i < sz; ++i) {
    T d = std::abs(p[i] - t[i]);
    s += d < delta ? T(0.5) * d * d : delta * (d - T(0.5) * delta);
  }
  n.val[0] = sz ? s / T(sz) : T(0);
  return var_of(n);
}

template <class T>
Var Tape<T>::cross_entropy(Var logits, std::span<const int32_t> labels) {
  const Node& X = node(logits);
  MF_NN_CHECK(static_cast<int>(labels.size()) == X.rows, "cross_entropy: one label per row");
  for (int32_t l : labels) MF_NN_CHECK(l >= 0 && l < X.cols, "cross_entropy: label out of range");
  Node& n = push(Op::kCrossEntropy, 1, 1, {logits});
  n.idx.assign(labels.begin(), labels.end());
  const int N = X.rows, C = X.cols;
  T* p = n.aux.ensure(static_cast<size_t>(N) * C);
  T* lse = n.aux2.ensure(static_cast<size_t>(N));
  const T* xv = node(logits).val;
  softmax_rows(xv, N, C, p, lse);
  T s = 0;
  for (int r = 0; r < N; ++r) s += lse[r] - xv[static_cast<size_t>(r) * C + n.idx[r]];
  n.val[0] = N ? s / T(N) : T(0);
  return var_of(n);
}

// ---------------------------------------------------------------- distributions

template <class T>
Var Tape<T>::categorical_log_prob(Var logits, std::span<const int32_t> actions, Var mask) {
  const Node& X = node(logits);
  MF_NN_CHECK(static_cast<int>(actions.size()) == X.rows,
              "categorical_log_prob: one action per row");
  for (int32_t a : actions)
    MF_NN_CHECK(a >= 0 && a < X.cols, "categorical_log_prob: action out of range");
  if (mask.valid())
    MF_NN_CHECK(node(mask).rows == X.rows && node(mask).cols == X.cols,
                "categorical_log_prob: mask shape");
  Node& n = push(Op::kCatLogProb, X.rows, 1, {logits, mask});
  n.idx.assign(actions.begin(), actions.end());
  const int C = X.cols;
  T* p = n.aux.ensure(static_cast<size_t>(n.rows) * C);
  const T* m = mask.valid() ? node(mask).val : nullptr;
  if (!m) {
    T* lse = n.aux2.ensure(static_cast<size_t>(n.rows));
    const T* xv = node(logits).val;
    softmax_rows(xv, n.rows, C, p, lse);
    for (int r = 0; r < n.rows; ++r) n.val[r] = xv[static_cast<size_t>(r) * C + n.idx[r]] - lse[r];
    return var_of(n);
  }
  T* lp = n.aux2.ensure(static_cast<size_t>(n.rows) * C);
  masked_softmax_rows<T>(node(logits).val, m, n.rows, C, p, lp);
  for (int r = 0; r < n.rows; ++r) n.val[r] = lp[static_cast<size_t>(r) * C + n.idx[r]];
  return var_of(n);
}

template <class T>
Var Tape<T>::categorical_entropy(Var logits, Var mask) {
  const Node& X = node(logits);
  if (mask.valid())
    MF_NN_CHECK(node(mask).rows == X.rows && node(mask).cols == X.cols,
                "categorical_entropy: mask shape");
  Node& n = push(Op::kCatEntropy, X.rows, 1, {logits, mask});
  const int C = X.cols;
  const size_t sz = static_cast<size_t>(n.rows) * C;
  T* p = n.aux.ensure(sz);
  T* lp = n.aux2.ensure(sz);
  const T* m = mask.valid() ? node(mask).val : nullptr;
  masked_softmax_rows<T>(node(logits).val, m, n.rows, C, p, lp);
  for (int r = 0; r < n.rows; ++r) {
    size_t o = static_cast<size_t>(r) * C;
    T h = 0;
    for (int c = 0; c < C; ++c) {
      if (p[o + c] > T(0)) {
        h -= p[o + c] * lp[o + c];
      } else {
        lp[o + c] = 0;
      }
    }
    n.val[r] = h;
  }
  return var_of(n);
}

template <class T>
Var Tape<T>::gumbel_softmax(Var logits, T tau, bool hard, rng::StreamKey key, uint64_t draw,
                            uint64_t row_offset) {
  return gumbel_rows(logits, tau, hard, key, draw,
                     [row_offset](int r) { return row_offset + static_cast<uint64_t>(r); });
}

template <class T>
Var Tape<T>::gumbel_softmax(Var logits, T tau, bool hard, rng::StreamKey key,
                            std::span<const uint64_t> row_ids, uint64_t draw) {
  MF_NN_CHECK(static_cast<int>(row_ids.size()) == rows(logits),
              "gumbel_softmax: one row id per row of the logits");
  return gumbel_rows(logits, tau, hard, key, draw,
                     [row_ids](int r) { return row_ids[static_cast<size_t>(r)]; });
}

template <class T>
template <class RowId>
Var Tape<T>::gumbel_rows(Var logits, T tau, bool hard, rng::StreamKey key, uint64_t draw,
                         RowId row_id) {
  MF_NN_CHECK(tau > T(0), "gumbel_softmax: temperature must be positive");
  const Node& X = node(logits);
  Node& n = push(Op::kGumbel, X.rows, X.cols, {logits});
  n.s0 = tau;
  const int C = n.cols;
  T* y = n.aux.ensure(n.size());
  const T* xv = node(logits).val;
  for (int r = 0; r < n.rows; ++r) {
    size_t o = static_cast<size_t>(r) * C;
    for (int c = 0; c < C; ++c) {
      double u = std::max(key.uniform(row_id(r), static_cast<uint64_t>(c), draw), 1e-300);
      T g = static_cast<T>(-pmath::log(-pmath::log(u)));
      n.val[o + c] = (xv[o + c] + g) / tau;  // perturbed logits, replaced below
    }
    masked_softmax_rows<T>(n.val + o, nullptr, 1, C, y + o, nullptr);
    if (hard) {
      int best = 0;
      for (int c = 1; c < C; ++c)
        if (y[o + c] > y[o + best]) best = c;
      for (int c = 0; c < C; ++c) n.val[o + c] = c == best ? T(1) : T(0);
    } else {
      std::memcpy(n.val + o, y + o, C * sizeof(T));
    }
  }
  return var_of(n);
}

template <class T>
Var Tape<T>::gaussian_sample(Var mu, Var logvar, rng::StreamKey key, uint64_t draw,
                             uint64_t row_offset) {
  MF_NN_CHECK(rows(mu) == rows(logvar) && cols(mu) == cols(logvar),
              "gaussian_sample: mu and logvar shapes differ");
  Node& n = push(Op::kGaussSample, rows(mu), cols(mu), {mu, logvar});
  T* eps = n.aux.ensure(n.size());
  T* sd = n.aux2.ensure(n.size());
  const T* m = node(mu).val;
  const T* lv = node(logvar).val;
  for (int r = 0; r < n.rows; ++r)
    for (int c = 0; c < n.cols; ++c) {
      size_t o = static_cast<size_t>(r) * n.cols + c;
      uint64_t row = row_offset + static_cast<uint64_t>(r);
      double u1 = key.uniform(row, static_cast<uint64_t>(c), 2 * draw);
      double u2 = key.uniform(row, static_cast<uint64_t>(c), 2 * draw + 1);
      eps[o] = static_cast<T>(std::sqrt(-2.0 * pmath::log(1.0 - u1)) * pmath::cos_2pi(u2));
      sd[o] = T(0.5) * lv[o];
    }
  exp_fixed(sd, sd, n.size());
  for (size_t o = 0; o < n.size(); ++o) n.val[o] = m[o] + sd[o] * eps[o];
  return var_of(n);
}

template <class T>
Var Tape<T>::gaussian_kl_std(Var mu, Var logvar) {
  MF_NN_CHECK(rows(mu) == rows(logvar) && cols(mu) == cols(logvar),
              "gaussian_kl_std: mu and logvar shapes differ");
  Node& n = push(Op::kGaussKl, rows(mu), 1, {mu, logvar});
  const int C = cols(mu);
  const T* m = node(mu).val;
  const T* lv = node(logvar).val;
  T* e = n.aux.ensure(static_cast<size_t>(n.rows) * C);  // e^logvar, kept for the backward pass
  exp_fixed(lv, e, static_cast<size_t>(n.rows) * C);
  for (int r = 0; r < n.rows; ++r) {
    T s = 0;
    for (int c = 0; c < C; ++c) {
      size_t o = static_cast<size_t>(r) * C + c;
      s += e[o] + m[o] * m[o] - T(1) - lv[o];
    }
    n.val[r] = T(0.5) * s;
  }
  return var_of(n);
}

// ---------------------------------------------------------------- backward

template <class T>
void Tape<T>::backward(Var loss, T seed, GradBuffer<T>* grads) {
  MF_NN_CHECK(loss.valid() && static_cast<size_t>(loss.id) < count_, "backward: invalid loss");
  MF_NN_CHECK(node(loss).rows == 1 && node(loss).cols == 1, "backward: loss must be 1 x 1");
  for (size_t i = 0; i < count_; ++i) {
    Node& n = *nodes_[i];
    n.grad_set = false;
    if (n.op == Op::kParam) {
      T* base = grads ? grads->data() : const_cast<ParamStore<T>*>(n.store)->grads();
      if (grads)
        MF_NN_CHECK(grads->size() == n.store->size(), "backward: GradBuffer layout mismatch");
      n.grad = base + n.offset;
      n.grad_set = true;  // accumulate into the store
    } else if (n.needs_grad) {
      n.grad = n.gbuf.ensure(n.size());
    } else {
      n.grad = nullptr;
    }
  }
  Node& l = node(loss);
  if (!l.needs_grad) return;
  if (l.op == Op::kParam) {
    l.grad[0] += seed;
    return;
  }
  l.grad[0] = seed;
  l.grad_set = true;
  for (int32_t i = loss.id; i >= 0; --i) {
    Node& n = *nodes_[static_cast<size_t>(i)];
    if (!n.needs_grad || !n.grad_set) continue;
    if (n.op == Op::kParam || n.op == Op::kLeaf || n.op == Op::kInput || n.op == Op::kDetach)
      continue;
    backward_node(n);
  }
}

template <class T>
void Tape<T>::backward_node(Node& n) {
  auto in = [&](int k) -> Node* { return n.in[k] >= 0 ? nodes_[n.in[k]] : nullptr; };
  auto wants = [](Node* p) { return p && p->needs_grad; };
  Node* a = in(0);
  Node* b = in(1);
  Node* c = in(2);
  auto G = n.g();
  const size_t sz = n.size();
  switch (n.op) {
    case Op::kMatmul: {
      // C = A' B' (M x N, depth K), A' = op(A), B' = op(B), G = dC.
      const bool ta = n.i0, tb = n.i1;
      const int M = n.rows, N = n.cols, K = ta ? a->rows : a->cols;
      const std::ptrdiff_t ac = a->cols, bc = b->cols;
      const std::ptrdiff_t sai = ta ? 1 : ac, sap = ta ? ac : 1;  // A'(i, p)
      const std::ptrdiff_t sbp = tb ? 1 : bc, sbj = tb ? bc : 1;  // B'(p, j)
      if (wants(a)) {
        if (!ta)  // dA = G B'^T: (M x K), depth N
          mm<T>(M, K, N, n.grad, N, 1, b->val, sbj, sbp, a->grad, a->grad_set, n.aux);
        else  // dA = (G B'^T)^T = B' G^T: (K x M), depth N
          mm<T>(K, M, N, b->val, sbp, sbj, n.grad, 1, N, a->grad, a->grad_set, n.aux);
        a->grad_set = true;
      }
      if (wants(b)) {
        if (!tb)  // dB = A'^T G: (K x N), depth M
          mm<T>(K, N, M, a->val, sap, sai, n.grad, N, 1, b->grad, b->grad_set, n.aux);
        else  // dB = (A'^T G)^T = G^T A': (N x K), depth M
          mm<T>(N, K, M, n.grad, 1, N, a->val, sai, sap, b->grad, b->grad_set, n.aux);
        b->grad_set = true;
      }
      break;
    }
    case Op::kAddBias: {
      if (wants(a)) acc(*a, G);
      if (wants(b)) {
        col_sums(n.grad, n.rows, n.cols, b->grad, b->grad_set);
        b->grad_set = true;
      }
      break;
    }
    case Op::kLinear: {
      const int fin = a->cols, fout = n.cols;
      if (n.act == Act::kRelu && wants(c)) {  // one pass: ReLU mask in place + bias gradient
        kernels::relu_backward_bias(n.grad, n.val, n.rows, fout, zeroed(*c).data());
      } else {
        act_backward(n.grad, n.val, sz, n.act, T(1));
        if (wants(c)) {
          col_sums(n.grad, n.rows, n.cols, c->grad, c->grad_set);
          c->grad_set = true;
        }
      }
      if (wants(b)) {  // dW (+)= X^T G
        gemm<T>(fin, fout, n.rows, a->val, 1, fin, n.grad, fout, b->grad, fout, b->grad_set);
        b->grad_set = true;
      }
      if (wants(a)) {  // dX (+)= G W^T, with W^T copied once (fout x fin) so B is row-major
        T* wt = n.aux.ensure(static_cast<size_t>(fin) * fout);
        MatMap<T>(wt, fout, fin) = CMatMap<T>(b->val, fin, fout).transpose();
        gemm<T>(n.rows, fin, fout, n.grad, fout, 1, wt, fin, a->grad, fin, a->grad_set);
        a->grad_set = true;
      }
      break;
    }
    case Op::kConv1d: {
      act_backward(n.grad, n.val, sz, n.act, T(1));
      const Conv1dShape& s = n.conv;
      const int lo = s.out_length(), kc = s.kernel * s.in_channels;
      const Eigen::Index crow = static_cast<Eigen::Index>(n.rows) * lo;
      const int co = s.out_channels, cr = static_cast<int>(crow);
      const T* cols = n.aux.data();
      if (wants(b)) {  // dW (+)= cols^T G
        gemm<T>(kc, co, cr, cols, 1, kc, n.grad, co, b->grad, co, b->grad_set);
        b->grad_set = true;
      }
      if (wants(c)) {
        col_sums(n.grad, cr, co, c->grad, c->grad_set);
        c->grad_set = true;
      }
      if (wants(a)) {
        T* dc = n.aux2.ensure(static_cast<size_t>(crow) * kc);
        // dcols = G W^T: W (kc x co) read as its transpose through mm's copy to scratch.
        mm<T>(cr, kc, co, n.grad, co, 1, b->val, 1, co, dc, false, n.gbuf2);
        auto dx = zeroed(*a);
        for (int i = 0; i < n.rows; ++i) {
          T* dxr = dx.data() + static_cast<size_t>(i) * a->cols;
          for (int o = 0; o < lo; ++o) {
            const T* src = dc + (static_cast<size_t>(i) * lo + o) * kc;
            for (int k = 0; k < s.kernel; ++k) {
              int li = o * s.stride - s.padding + k;
              if (li < 0 || li >= s.length) continue;
              T* d = dxr + static_cast<size_t>(li) * s.in_channels;
              const T* sk = src + k * s.in_channels;
              for (int ch = 0; ch < s.in_channels; ++ch) d[ch] += sk[ch];
            }
          }
        }
      }
      break;
    }
    case Op::kLayerNorm: {
      const int C = n.cols;
      const T* xhat = n.aux.data();
      const T* rstd = n.aux2.data();
      const T* gam = b ? b->val : nullptr;
      if (wants(b)) {
        T* gg = zeroed(*b).data();
        for (int r = 0; r < n.rows; ++r)
          for (int j = 0; j < C; ++j) {
            size_t o = static_cast<size_t>(r) * C + j;
            gg[j] += n.grad[o] * xhat[o];
          }
      }
      if (wants(c)) {
        col_sums(n.grad, n.rows, C, c->grad, c->grad_set);
        c->grad_set = true;
      }
      if (wants(a) && C > 0) {
        T* dx = zeroed(*a).data();
        for (int r = 0; r < n.rows; ++r) {
          size_t o = static_cast<size_t>(r) * C;
          T m1 = 0, m2 = 0;
          for (int j = 0; j < C; ++j) {
            T dh = n.grad[o + j] * (gam ? gam[j] : T(1));
            m1 += dh;
            m2 += dh * xhat[o + j];
          }
          m1 /= T(C);
          m2 /= T(C);
          for (int j = 0; j < C; ++j) {
            T dh = n.grad[o + j] * (gam ? gam[j] : T(1));
            dx[o + j] += rstd[r] * (dh - m1 - xhat[o + j] * m2);
          }
        }
      }
      break;
    }
    case Op::kAct: {
      if (!wants(a)) break;
      act_backward(n.grad, n.val, sz, n.act, n.s0);
      acc(*a, G);
      break;
    }
    case Op::kSoftmax: {
      if (!wants(a)) break;
      const int C = n.cols;
      T* dx = zeroed(*a).data();
      for (int r = 0; r < n.rows; ++r) {
        size_t o = static_cast<size_t>(r) * C;
        T dot = 0;
        for (int j = 0; j < C; ++j) dot += n.grad[o + j] * n.val[o + j];
        for (int j = 0; j < C; ++j) dx[o + j] += n.val[o + j] * (n.grad[o + j] - dot);
      }
      break;
    }
    case Op::kLogSoftmax: {
      if (!wants(a)) break;
      const int C = n.cols;
      const T* p = n.aux.data();
      T* dx = zeroed(*a).data();
      for (int r = 0; r < n.rows; ++r) {
        size_t o = static_cast<size_t>(r) * C;
        T s = 0;
        for (int j = 0; j < C; ++j)
          if (std::isfinite(n.val[o + j])) s += n.grad[o + j];
        for (int j = 0; j < C; ++j)
          if (std::isfinite(n.val[o + j])) dx[o + j] += n.grad[o + j] - p[o + j] * s;
      }
      break;
    }
    case Op::kConcat: {
      int off = 0;
      for (int32_t id : n.inputs) {
        Node& p = *nodes_[static_cast<size_t>(id)];
        if (p.needs_grad) {
          const size_t w = static_cast<size_t>(p.cols), ld = static_cast<size_t>(n.cols);
          if (p.grad_set) {
            kernels::add_block(p.grad, w, n.grad + off, ld, n.rows, p.cols);
          } else {  // copied, not added to zeros: -0 stays -0
            for (int r = 0; r < n.rows; ++r)
              std::memcpy(p.grad + r * w, n.grad + r * ld + off, w * sizeof(T));
            p.grad_set = true;
          }
        }
        off += p.cols;
      }
      break;
    }
    case Op::kSlice: {
      if (wants(a))
        kernels::add_block(zeroed(*a).data() + n.i0, static_cast<size_t>(a->cols), n.grad,
                           static_cast<size_t>(n.cols), n.rows, n.cols);
      break;
    }
    case Op::kGather: {
      if (!wants(a)) break;
      kernels::scatter_add_rows(zeroed(*a).data(), n.grad, n.idx.data(), n.rows, n.cols);
      break;
    }
    case Op::kScatterAdd: {
      if (!wants(a)) break;
      kernels::gather_add_rows(zeroed(*a).data(), n.grad, n.idx.data(), nullptr, a->rows, n.cols);
      break;
    }
    case Op::kSelectCols: {
      if (!wants(a)) break;
      auto dx = zeroed(*a);
      for (int i = 0; i < n.rows; ++i) dx(i, n.idx[i]) += n.grad[i];
      break;
    }
    case Op::kSegMean: {
      if (!wants(a)) break;
      kernels::gather_add_rows(zeroed(*a).data(), n.grad, n.idx.data(), n.aux.data(), a->rows,
                               n.cols);
      break;
    }
    case Op::kSegSoftmax: {
      if (!wants(a)) break;
      const int C = n.cols;
      const size_t sc = static_cast<size_t>(n.i0) * C;
      T* dot = n.aux.data();  // the maxima are no longer needed
      std::fill(dot, dot + sc, T(0));
      for (int e = 0; e < n.rows; ++e) {
        size_t so = static_cast<size_t>(n.idx[e]) * C, o = static_cast<size_t>(e) * C;
        for (int j = 0; j < C; ++j) dot[so + j] += n.grad[o + j] * n.val[o + j];
      }
      T* dx = zeroed(*a).data();
      for (int e = 0; e < n.rows; ++e) {
        size_t so = static_cast<size_t>(n.idx[e]) * C, o = static_cast<size_t>(e) * C;
        for (int j = 0; j < C; ++j) dx[o + j] += n.val[o + j] * (n.grad[o + j] - dot[so + j]);
      }
      break;
    }
    case Op::kAdd: {
      if (wants(a)) acc(*a, G);
      if (wants(b)) acc(*b, G);
      break;
    }
    case Op::kSub: {
      if (wants(a)) acc(*a, G);
      if (wants(b)) acc(*b, -G);
      break;
    }
    case Op::kMul: {
      if (wants(a)) acc(*a, G.cwiseProduct(CMatMap<T>(b->val, b->rows, b->cols)));
      if (wants(b)) acc(*b, G.cwiseProduct(CMatMap<T>(a->val, a->rows, a->cols)));
      break;
    }
    case Op::kMin:
    case Op::kMax: {
      const bool is_min = n.op == Op::kMin;
      T* da = wants(a) ? zeroed(*a).data() : nullptr;
      T* db = wants(b) ? zeroed(*b).data() : nullptr;
      for (size_t i = 0; i < sz; ++i) {
        bool pick_a = is_min ? a->val[i] <= b->val[i] : a->val[i] >= b->val[i];
        if (pick_a && da) da[i] += n.grad[i];
        if (!pick_a && db) db[i] += n.grad[i];
      }
      break;
    }
    case Op::kMulCol: {
      if (wants(a)) {
        T* dx = zeroed(*a).data();
        for (int r = 0; r < n.rows; ++r)
          for (int j = 0; j < n.cols; ++j) {
            size_t o = static_cast<size_t>(r) * n.cols + j;
            dx[o] += n.grad[o] * b->val[r];
          }
      }
      if (wants(b)) {
        T* dcv = zeroed(*b).data();
        for (int r = 0; r < n.rows; ++r)
          for (int j = 0; j < n.cols; ++j) {
            size_t o = static_cast<size_t>(r) * n.cols + j;
            dcv[r] += n.grad[o] * a->val[o];
          }
      }
      break;
    }
    case Op::kScale: {
      if (!wants(a)) break;
      if (a->grad_set) {
        kernels::add_scaled(a->grad, n.grad, n.s0, sz);
      } else {
        kernels::assign_scaled(a->grad, n.grad, n.s0, sz);
        a->grad_set = true;
      }
      break;
    }
    case Op::kAddScalar: {
      if (wants(a)) acc(*a, G);
      break;
    }
    case Op::kExp: {
      if (wants(a)) acc(*a, G.cwiseProduct(n.v()));
      break;
    }
    case Op::kLog: {
      if (wants(a)) acc(*a, G.cwiseQuotient(CMatMap<T>(a->val, a->rows, a->cols)));
      break;
    }
    case Op::kClamp: {
      if (!wants(a)) break;
      T* dx = zeroed(*a).data();
      for (size_t i = 0; i < sz; ++i)
        if (a->val[i] >= n.s0 && a->val[i] <= n.s1) dx[i] += n.grad[i];
      break;
    }
    case Op::kSum:
    case Op::kMean: {
      if (!wants(a)) break;
      T g = n.grad[0];
      if (n.op == Op::kMean) g = a->size() ? g / T(a->size()) : T(0);
      acc(*a, Mat<T>::Constant(a->rows, a->cols, g));
      break;
    }
    case Op::kSumRows: {
      if (!wants(a)) break;
      T* dx = zeroed(*a).data();
      for (int r = 0; r < a->rows; ++r)
        for (int j = 0; j < a->cols; ++j) dx[static_cast<size_t>(r) * a->cols + j] += n.grad[j];
      break;
    }
    case Op::kSumCols: {
      if (!wants(a)) break;
      T* dx = zeroed(*a).data();
      for (int r = 0; r < a->rows; ++r)
        for (int j = 0; j < a->cols; ++j) dx[static_cast<size_t>(r) * a->cols + j] += n.grad[r];
      break;
    }
    case Op::kMse: {
      const size_t m = a->size();
      if (!m) break;
      T k = T(2) * n.grad[0] / T(m);
      CMatMap<T> P(a->val, a->rows, a->cols), Tg(b->val, b->rows, b->cols);
      if (wants(a)) acc(*a, (P - Tg) * k);
      if (wants(b)) acc(*b, (Tg - P) * k);
      break;
    }
    case Op::kHuber: {
      const size_t m = a->size();
      if (!m) break;
      T k = n.grad[0] / T(m), delta = n.s0;
      T* da = wants(a) ? zeroed(*a).data() : nullptr;
      T* db = wants(b) ? zeroed(*b).data() : nullptr;
      for (size_t i = 0; i < m; ++i) {
        T d = a->val[i] - b->val[i];
        T gd = std::abs(d) < delta ? d : (d > 0 ? delta : -delta);
        if (da) da[i] += k * gd;
        if (db) db[i] -= k * gd;
      }
      break;
    }
    case Op::kCrossEntropy: {
      if (!wants(a) || a->rows == 0) break;
      const int C = a->cols;
      T k = n.grad[0] / T(a->rows);
      T* dx = zeroed(*a).data();
      const T* p = n.aux.data();
      for (int r = 0; r < a->rows; ++r) {
        size_t o = static_cast<size_t>(r) * C;
        for (int j = 0; j < C; ++j) dx[o + j] += k * p[o + j];
        dx[o + n.idx[r]] -= k;
      }
      break;
    }
    case Op::kCatLogProb: {
      if (!wants(a)) break;
      const int C = a->cols;
      T* dx = zeroed(*a).data();
      const T* p = n.aux.data();
      for (int r = 0; r < n.rows; ++r) {
        size_t o = static_cast<size_t>(r) * C;
        T g = n.grad[r];
        for (int j = 0; j < C; ++j) dx[o + j] -= g * p[o + j];
        dx[o + n.idx[r]] += g;
      }
      break;
    }
    case Op::kCatEntropy: {
      if (!wants(a)) break;
      const int C = a->cols;
      T* dx = zeroed(*a).data();
      const T* p = n.aux.data();
      const T* lp = n.aux2.data();
      for (int r = 0; r < n.rows; ++r) {
        size_t o = static_cast<size_t>(r) * C;
        T g = n.grad[r], h = n.val[r];
        for (int j = 0; j < C; ++j) dx[o + j] -= g * p[o + j] * (lp[o + j] + h);
      }
      break;
    }
    case Op::kGumbel: {
      if (!wants(a)) break;
      const int C = n.cols;
      const T* y = n.aux.data();
      const T inv_tau = T(1) / n.s0;
      T* dx = zeroed(*a).data();
      for (int r = 0; r < n.rows; ++r) {
        size_t o = static_cast<size_t>(r) * C;
        T dot = 0;
        for (int j = 0; j < C; ++j) dot += n.grad[o + j] * y[o + j];
        for (int j = 0; j < C; ++j) dx[o + j] += inv_tau * y[o + j] * (n.grad[o + j] - dot);
      }
      break;
    }
    case Op::kGaussSample: {
      if (wants(a)) acc(*a, G);
      if (wants(b)) {
        T* dl = zeroed(*b).data();
        const T* eps = n.aux.data();
        const T* sd = n.aux2.data();
        for (size_t i = 0; i < sz; ++i) dl[i] += n.grad[i] * eps[i] * T(0.5) * sd[i];
      }
      break;
    }
    case Op::kGaussKl: {
      const int C = a->cols;
      T* dm = wants(a) ? zeroed(*a).data() : nullptr;
      T* dl = wants(b) ? zeroed(*b).data() : nullptr;
      for (int r = 0; r < n.rows; ++r)
        for (int j = 0; j < C; ++j) {
          size_t o = static_cast<size_t>(r) * C + j;
          if (dm) dm[o] += n.grad[r] * a->val[o];
          if (dl) dl[o] += n.grad[r] * T(0.5) * (n.aux.data()[o] - T(1));
        }
      break;
    }
    default:
      break;
  }
}

// ---------------------------------------------------------------- sampling helpers

template <class T>
void categorical_sample(ConstRef<T> logits, const ConstRef<T>* mask, rng::StreamKey key,
                        uint64_t draw, std::span<int32_t> actions) {
  const int N = static_cast<int>(logits.rows()), C = static_cast<int>(logits.cols());
  MF_NN_CHECK(static_cast<int>(actions.size()) == N, "categorical_sample: one action per row");
  constexpr int kStack = 64;
  MF_NN_CHECK(C <= kStack, "categorical_sample: at most 64 categories");
  T x[kStack], m[kStack], p[kStack];
  for (int r = 0; r < N; ++r) {
    for (int c = 0; c < C; ++c) {
      x[c] = logits(r, c);
      if (mask) m[c] = (*mask)(r, c);
    }
    masked_softmax_rows<T>(x, mask ? m : nullptr, 1, C, p, nullptr);
    double u = key.uniform(static_cast<uint64_t>(r), 0, draw);
    double cum = 0;
    int pick = -1;
    for (int c = 0; c < C; ++c) {
      if (p[c] <= T(0)) continue;
      pick = c;  // last allowed category absorbs rounding
      cum += static_cast<double>(p[c]);
      if (u < cum) break;
    }
    actions[r] = pick;
  }
}

template <class T>
void categorical_argmax(ConstRef<T> logits, const ConstRef<T>* mask, std::span<int32_t> actions) {
  const int N = static_cast<int>(logits.rows()), C = static_cast<int>(logits.cols());
  MF_NN_CHECK(static_cast<int>(actions.size()) == N, "categorical_argmax: one action per row");
  for (int r = 0; r < N; ++r) {
    bool any = false;
    if (mask)
      for (int c = 0; c < C; ++c) any |= (*mask)(r, c) != T(0);
    int best = -1;
    for (int c = 0; c < C; ++c) {
      if (any && (*mask)(r, c) == T(0)) continue;
      if (best < 0 || logits(r, c) > logits(r, best)) best = c;
    }
    actions[r] = best;
  }
}

template class Tape<float>;
template class Tape<double>;
template void categorical_sample<float>(ConstRef<float>, const ConstRef<float>*, rng::StreamKey,
                                        uint64_t, std::span<int32_t>);
template void categorical_sample<double>(ConstRef<double>, const ConstRef<double>*, rng::StreamKey,
                                         uint64_t, std::span<int32_t>);
template void categorical_argmax<float>(ConstRef<float>, const ConstRef<float>*,
                                        std::span<int32_t>);
template void categorical_argmax<double>(ConstRef<double>, const ConstRef<double>*,
                                         std::span<int32_t>);

}  // namespace mf::nn
