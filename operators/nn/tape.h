// Matrix-level reverse-mode tape. Every op records one node that owns its output buffer (and
// whatever it needs for backward); buffers are keyed by the node's position on the tape, so
// after reset() the same sequence of ops reuses the same memory and allocates nothing.
// The tape is an explicit object: one per update (or per row shard), never thread-local.
//
// Conventions: values are row-major matrices, rows = samples, cols = features. Parameters enter
// through param(); their gradients accumulate (+=) into the ParamStore's gradient buffer, or into
// a GradBuffer passed to backward() when row shards run on separate threads.
// Ops run single-threaded (no OpenMP); Eigen GEMM kernels do the products.
#pragma once

#include <cstdint>
#include <initializer_list>
#include <span>
#include <vector>

#include "base/counter_rng.h"
#include "operators/nn/params.h"
#include "operators/nn/tensor.h"

namespace mf::nn {

enum class Act : uint8_t { kNone, kRelu, kTanh, kSigmoid, kElu };

// Handle to a node of a tape; valid until the tape's next reset().
struct Var {
  int32_t id = -1;
  bool valid() const { return id >= 0; }
};

// Geometry of a 1-D convolution over a feature vector laid out channels-last:
// feature index = position * channels + channel. Output is laid out the same way.
struct Conv1dShape {
  int in_channels = 1;
  int length = 0;  // input positions
  int out_channels = 1;
  int kernel = 3;
  int stride = 1;
  int padding = 0;
  int out_length() const { return (length + 2 * padding - kernel) / stride + 1; }
};

namespace detail {
enum class TapeOp : uint8_t {
  kInput,
  kLeaf,
  kParam,
  kDetach,
  kMatmul,
  kAddBias,
  kLinear,
  kConv1d,
  kLayerNorm,
  kAct,
  kSoftmax,
  kLogSoftmax,
  kConcat,
  kSlice,
  kGather,
  kScatterAdd,
  kSelectCols,
  kSegMean,
  kSegSoftmax,
  kAdd,
  kSub,
  kMul,
  kMulCol,
  kScale,
  kAddScalar,
  kExp,
  kLog,
  kClamp,
  kMin,
  kMax,
  kSum,
  kMean,
  kSumRows,
  kSumCols,
  kMse,
  kHuber,
  kCrossEntropy,
  kCatLogProb,
  kCatEntropy,
  kGumbel,
  kGaussSample,
  kGaussKl,
};
}  // namespace detail

template <class T>
class Tape {
 public:
  explicit Tape(size_t reserve_nodes = 256);
  Tape(const Tape&) = delete;
  Tape& operator=(const Tape&) = delete;
  ~Tape();

  // Forget all nodes; their buffers stay for the next pass.
  void reset();
  size_t size() const { return count_; }

  // --- leaves ---
  Var input(ConstRef<T> x);  // constant data (copied), no gradient
  // Constant data read in place (no copy); the memory must stay unchanged until backward().
  Var view(const T* data, int rows, int cols);
  Var leaf(ConstRef<T> x);       // copied, gradient available through grad() after backward
  Var param(const Param<T>& p);  // reads the store's value in place, accumulates its gradient
  Var detach(Var x);             // same value, gradient stops here

  // --- linear algebra ---
  Var matmul(Var a, Var b, bool transpose_a = false, bool transpose_b = false);
  Var add_bias(Var x, Var bias);  // bias 1 x C broadcast over rows
  // act(x * w + b), fused: one product, one pass for bias + activation; b may be invalid.
  Var linear(Var x, Var w, Var b, Act act = Act::kNone);
  // Conv over channels-last features; w is (kernel*in_channels) x out_channels, b 1 x out.
  Var conv1d(Var x, Var w, Var b, const Conv1dShape& shape, Act act = Act::kNone);
  Var layer_norm(Var x, Var gamma, Var beta, T eps = T(1e-5));  // gamma/beta may be invalid

  // --- activations ---
  Var activation(Var x, Act act, T elu_alpha = T(1));
  Var relu(Var x) { return activation(x, Act::kRelu); }
  Var tanh(Var x) { return activation(x, Act::kTanh); }
  Var sigmoid(Var x) { return activation(x, Act::kSigmoid); }
  Var elu(Var x, T alpha = T(1)) { return activation(x, Act::kElu, alpha); }
  // Row-wise, max-shifted. mask (same shape, 1 = allowed, 0 = forbidden) may be invalid;
  // forbidden entries get probability 0 / log-probability -inf; an all-forbidden row is
  // treated as unmasked.
  Var softmax(Var x, Var mask = Var{});
  Var log_softmax(Var x, Var mask = Var{});

  // --- shape ---
  Var concat_cols(std::initializer_list<Var> parts);
  Var concat_cols(std::span<const Var> parts);
  Var slice_cols(Var x, int begin, int width);
  Var gather_rows(Var x, std::span<const int32_t> rows);                     // out[i] = x[rows[i]]
  Var scatter_add_rows(Var x, std::span<const int32_t> rows, int out_rows);  // out[rows[i]] += x[i]
  Var select_cols(Var x, std::span<const int32_t> cols);  // N x 1: out[i] = x(i, cols[i])

  // --- graph aggregation over an edge list: x is E x C, segment[e] in [0, segments) ---
  Var segment_sum(Var x, std::span<const int32_t> segment, int segments);
  Var segment_mean(Var x, std::span<const int32_t> segment, int segments);     // empty -> 0
  Var segment_softmax(Var x, std::span<const int32_t> segment, int segments);  // E x C

  // --- elementwise ---
  Var add(Var a, Var b);
  Var sub(Var a, Var b);
  Var mul(Var a, Var b);
  Var mul_col(Var x, Var c);  // x N x C times c N x 1 broadcast over columns
  Var scale(Var x, T s);
  Var add_scalar(Var x, T s);
  Var exp(Var x);
  Var log(Var x);
  Var clamp(Var x, T lo, T hi);  // gradient passes where lo <= x <= hi
  Var minimum(Var a, Var b);     // ties go to a
  Var maximum(Var a, Var b);     // ties go to a

  // --- reductions ---
  Var sum(Var x);       // 1 x 1
  Var mean(Var x);      // 1 x 1 (0 for an empty input)
  Var sum_rows(Var x);  // 1 x C
  Var sum_cols(Var x);  // N x 1

  // --- losses (means over all elements / rows; 0 for empty inputs) ---
  Var mse_loss(Var pred, Var target);
  Var huber_loss(Var pred, Var target, T delta = T(1));  // PyTorch HuberLoss
  Var cross_entropy(Var logits, std::span<const int32_t> labels);

  // --- distributions ---
  Var categorical_log_prob(Var logits, std::span<const int32_t> actions,
                           Var mask = Var{});             // N x 1
  Var categorical_entropy(Var logits, Var mask = Var{});  // N x 1
  // softmax((logits + Gumbel noise) / tau); hard: value is one-hot of the argmax, gradient is the
  // soft sample's (straight-through). Noise for element (i, j) is key.uniform(i, j, draw).
  // Row i of this tape draws as row row_offset + i, so row shards can reproduce a full batch.
  Var gumbel_softmax(Var logits, T tau, bool hard, rng::StreamKey key, uint64_t draw = 0,
                     uint64_t row_offset = 0);
  // The same with an explicit id per row (row i draws key.uniform(row_ids[i], j, draw)): an
  // update over a shuffled minibatch reproduces exactly the noise each row had when it was
  // sampled (e.g. ids step * E * N + env * N + agent). row_ids.size() must equal the rows.
  Var gumbel_softmax(Var logits, T tau, bool hard, rng::StreamKey key,
                     std::span<const uint64_t> row_ids, uint64_t draw = 0);
  // mu + exp(logvar / 2) * eps with eps ~ N(0, 1) (Box-Muller from draws 2*draw, 2*draw + 1).
  Var gaussian_sample(Var mu, Var logvar, rng::StreamKey key, uint64_t draw = 0,
                      uint64_t row_offset = 0);
  // KL(N(mu, exp(logvar)) || N(0, 1)) per row, N x 1.
  Var gaussian_kl_std(Var mu, Var logvar);

  // --- backward ---
  // Seeds d loss = seed (loss must be 1 x 1) and propagates. Param gradients
  // accumulate into grads if given, else into each param's store.
  void backward(Var loss, T seed = T(1), GradBuffer<T>* grads = nullptr);

  MatMap<T> value(Var v);
  CMatMap<T> value(Var v) const;
  // Gradient of a node after backward(); zero matrix if no gradient reached it.
  MatMap<T> grad(Var v);
  int rows(Var v) const;
  int cols(Var v) const;
  T scalar(Var v) const;  // value of a 1 x 1 node

 private:
  template <class RowId>
  Var gumbel_rows(Var logits, T tau, bool hard, rng::StreamKey key, uint64_t draw, RowId row_id);
  using Op = detail::TapeOp;
  struct Node;

  Node& push(Op op, int rows, int cols, std::initializer_list<Var> in);
  Node& node(Var v) { return *nodes_[static_cast<size_t>(v.id)]; }
  const Node& node(Var v) const { return *nodes_[static_cast<size_t>(v.id)]; }
  Var var_of(const Node& n) const;
  Var unary(Op op, Var x);
  Var binary(Op op, Var a, Var b);
  void backward_node(Node& n);

  std::vector<Node*> nodes_;  // owned; pointers stay put while the vector grows
  size_t count_ = 0;
};

// Non-differentiable helpers on plain matrices.
// Inverse-CDF sample per row from softmax(logits) restricted to mask (may be null), with
// uniform key.uniform(row, 0, draw). Writes one action per row.
template <class T>
void categorical_sample(ConstRef<T> logits, const ConstRef<T>* mask, rng::StreamKey key,
                        uint64_t draw, std::span<int32_t> actions);
template <class T>
void categorical_argmax(ConstRef<T> logits, const ConstRef<T>* mask, std::span<int32_t> actions);

}  // namespace mf::nn
