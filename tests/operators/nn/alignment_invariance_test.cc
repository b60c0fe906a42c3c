// Address independence of mf_nn: every computation must give the same bits wherever its data
// lives. Each case runs once per float offset k = 0..15 inside a 64-byte line: inputs read in
// place (tape views, infer inputs and outputs) are copies placed k floats after a 64-byte
// boundary, and the junk allocated before a module, optimiser or workspace differs per k.
// (ParamStore keeps every tensor 64-byte aligned, so parameters, gradients and optimiser moments
// cannot be shifted; the tests check that they do not depend on the heap layout either.)
// Outputs, losses and gradients must match offset 0 bit for bit.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <functional>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "base/counter_rng.h"
#include "operators/nn/modules.h"
#include "operators/nn/optim.h"
#include "operators/nn/params.h"
#include "operators/nn/tape.h"

namespace mf::nn {
namespace {

constexpr int kOffsets = 16;  // floats in a 64-byte line

std::vector<float> random_floats(size_t n, uint64_t seed, double lo = -2.0, double hi = 2.0) {
  auto key = rng::StreamKey::make(seed, rng::stream_id("test.align"), 0, 0);
  std::vector<float> v(n);
  for (size_t i = 0; i < n; ++i) v[i] = static_cast<float>(lo + (hi - lo) * key.uniform(i, 0, 0));
  return v;
}

// A copy of some floats placed `offset` floats after a 64-byte boundary.
class Shifted {
 public:
  Shifted(const std::vector<float>& src, int offset) : storage_(src.size() + kOffsets) {
    ptr_ = storage_.data() + offset;
    std::copy(src.begin(), src.end(), ptr_);
  }
  float* data() { return ptr_; }

 private:
  std::vector<float, Eigen::aligned_allocator<float>> storage_;
  float* ptr_ = nullptr;
};

// Allocations that stay alive while a case runs, different per k, so that everything allocated
// afterwards lands elsewhere.
struct Junk {
  explicit Junk(int k) {
    for (int i = 0; i < 3 * k + 1; ++i)
      blocks.push_back(std::make_unique<char[]>(16 * i + 8 * k + 4));
    for (size_t i = 0; i < blocks.size(); i += 2) blocks[i].reset();
  }
  std::vector<std::unique_ptr<char[]>> blocks;
};

bool same_bits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

// Index of the first differing element, for the failure message.
std::string first_difference(const std::vector<float>& a, const std::vector<float>& b) {
  std::ostringstream os;
  if (a.size() != b.size()) {
    os << "sizes " << a.size() << " vs " << b.size();
    return os.str();
  }
  for (size_t i = 0; i < a.size(); ++i)
    if (std::memcmp(&a[i], &b[i], sizeof(float)) != 0) {
      os.precision(9);
      os << "element " << i << ": " << a[i] << " vs " << b[i] << " (of " << a.size() << ")";
      return os.str();
    }
  return "none";
}

// Inputs of one case. Parameters live in a ParamStore (which keeps every tensor 64-byte
// aligned, so their gradients are checked there); in view mode every parameter input is instead
// a tape view of a copy placed k floats off a 64-byte boundary (forward values only: views take
// no gradient). Views listed in Shapes::views are always read in place at offset k.
struct Shapes {
  std::vector<std::pair<int, int>> params;  // rows x cols, initialised from random floats
  std::vector<std::pair<int, int>> views;   // constant inputs read in place
};

struct Case {
  ParamStore<float> store;
  std::vector<Param<float>> params;
  std::vector<Shifted> param_copies, views;
  Tape<float> tape;
  bool as_views = false;

  Case(const Shapes& s, int k, uint64_t seed, bool views_mode) : as_views(views_mode) {
    for (size_t i = 0; i < s.params.size(); ++i) {
      auto [r, c] = s.params[i];
      std::string name = "p";
      name += std::to_string(i);
      params.push_back(store.add(name, r, c));
      auto v = random_floats(static_cast<size_t>(r) * c, seed * 100 + i);
      std::copy(v.begin(), v.end(), params.back().value().data());
      param_copies.emplace_back(v, k);
    }
    for (size_t i = 0; i < s.views.size(); ++i) {
      auto [r, c] = s.views[i];
      views.emplace_back(random_floats(static_cast<size_t>(r) * c, seed * 100 + 50 + i), k);
    }
    store.zero_grad();
  }
  Var p(size_t i) {
    if (!as_views) return tape.param(params[i]);
    return tape.view(param_copies[i].data(), params[i].rows(), params[i].cols());
  }
  Var v(size_t i, const Shapes& s) {
    return tape.view(views[i].data(), s.views[i].first, s.views[i].second);
  }
  std::vector<float> grads() const {
    return std::vector<float>(store.grads(), store.grads() + store.size());
  }
};

// Runs build(case) -> output at every offset, in parameter mode and in view mode; loss =
// sum(output .* weights) with weights read in place at the same offset; compares output, loss
// and (parameter mode) the parameter gradients with offset 0.
using Build = std::function<Var(Case&, const Shapes&)>;

void expect_invariant(const std::string& what, const Shapes& shapes, const Build& build,
                      uint64_t seed = 1) {
  for (bool views_mode : {false, true}) {
    SCOPED_TRACE(what + (views_mode ? " (inputs as views)" : " (inputs as parameters)"));
    std::vector<float> ref;
    for (int k = 0; k < kOffsets; ++k) {
      Case c(shapes, k, seed, views_mode);
      c.tape.reset();
      Var y = build(c, shapes);
      const int r = c.tape.rows(y), cols = c.tape.cols(y);
      Shifted w(random_floats(static_cast<size_t>(r) * cols, seed + 999), k);
      Var loss = c.tape.sum(c.tape.mul(y, c.tape.view(w.data(), r, cols)));
      if (!views_mode) c.tape.backward(loss);
      auto yv = c.tape.value(y);
      std::vector<float> got(yv.data(), yv.data() + yv.size());
      got.push_back(c.tape.scalar(loss));
      auto g = c.grads();
      got.insert(got.end(), g.begin(), g.end());
      if (k == 0) {
        ref = got;
        continue;
      }
      EXPECT_TRUE(same_bits(ref, got))
          << "offset " << k << ", first difference at " << first_difference(ref, got);
    }
  }
}

constexpr int kR = 37;  // rows: not a multiple of anything
constexpr int kC = 23;  // cols: more than one 16-float packet, with a tail

TEST(AlignmentInvariance, ReductionsOfParametersAndViews) {
  Shapes s{{{kR, kC}}, {{kR, kC}}};
  expect_invariant("sum", s, [](Case& c, const Shapes&) { return c.tape.sum(c.p(0)); });
  expect_invariant("mean", s, [](Case& c, const Shapes&) { return c.tape.mean(c.p(0)); });
  expect_invariant("sum_rows", s, [](Case& c, const Shapes&) { return c.tape.sum_rows(c.p(0)); });
  expect_invariant("sum_cols", s, [](Case& c, const Shapes&) { return c.tape.sum_cols(c.p(0)); });
  expect_invariant("sum of view", s,
                   [](Case& c, const Shapes& sh) { return c.tape.sum(c.v(0, sh)); });
  expect_invariant("mean of view", s, [](Case& c, const Shapes& sh) {
    return c.tape.add(c.tape.mean(c.v(0, sh)), c.tape.mean(c.p(0)));
  });
  expect_invariant("sum_cols of view", s, [](Case& c, const Shapes& sh) {
    return c.tape.mul_col(c.p(0), c.tape.sum_cols(c.v(0, sh)));
  });
  expect_invariant("mse", s,
                   [](Case& c, const Shapes& sh) { return c.tape.mse_loss(c.p(0), c.v(0, sh)); });
  expect_invariant("huber", s, [](Case& c, const Shapes& sh) {
    return c.tape.huber_loss(c.p(0), c.v(0, sh), 0.7f);
  });
}

TEST(AlignmentInvariance, LinearAlgebraOps) {
  expect_invariant("matmul", Shapes{{{kR, 19}, {19, kC}}, {}},
                   [](Case& c, const Shapes&) { return c.tape.matmul(c.p(0), c.p(1)); });
  expect_invariant("matmul^T", Shapes{{{19, kR}, {kC, 19}}, {}}, [](Case& c, const Shapes&) {
    return c.tape.matmul(c.p(0), c.p(1), true, true);
  });
  expect_invariant("matmul view", Shapes{{{19, kC}}, {{kR, 19}}},
                   [](Case& c, const Shapes& sh) { return c.tape.matmul(c.v(0, sh), c.p(0)); });
  expect_invariant("add_bias", Shapes{{{kR, kC}, {1, kC}}, {}},
                   [](Case& c, const Shapes&) { return c.tape.add_bias(c.p(0), c.p(1)); });
  for (Act act : {Act::kNone, Act::kRelu, Act::kTanh, Act::kSigmoid, Act::kElu}) {
    expect_invariant("linear act " + std::to_string(static_cast<int>(act)),
                     Shapes{{{kR, 19}, {19, kC}, {1, kC}}, {}}, [act](Case& c, const Shapes&) {
                       return c.tape.linear(c.p(0), c.p(1), c.p(2), act);
                     });
    expect_invariant("linear view act " + std::to_string(static_cast<int>(act)),
                     Shapes{{{19, 70}, {1, 70}}, {{kR, 19}}}, [act](Case& c, const Shapes& sh) {
                       return c.tape.linear(c.v(0, sh), c.p(0), c.p(1), act);
                     });
  }
  Conv1dShape cs{3, 8, 5, 3, 1, 1};
  expect_invariant("conv1d", Shapes{{{kR, 24}, {9, 5}, {1, 5}}, {}}, [cs](Case& c, const Shapes&) {
    return c.tape.conv1d(c.p(0), c.p(1), c.p(2), cs, Act::kTanh);
  });
  expect_invariant(
      "layer_norm", Shapes{{{kR, kC}, {1, kC}, {1, kC}}, {}},
      [](Case& c, const Shapes&) { return c.tape.layer_norm(c.p(0), c.p(1), c.p(2)); });
  expect_invariant(
      "layer_norm view", Shapes{{{1, kC}, {1, kC}}, {{kR, kC}}},
      [](Case& c, const Shapes& sh) { return c.tape.layer_norm(c.v(0, sh), c.p(0), c.p(1)); });
}

TEST(AlignmentInvariance, ActivationsAndSoftmax) {
  Shapes s{{{kR, kC}}, {{kR, kC}}};
  for (Act act : {Act::kRelu, Act::kTanh, Act::kSigmoid, Act::kElu})
    expect_invariant(
        "activation " + std::to_string(static_cast<int>(act)), s,
        [act](Case& c, const Shapes&) { return c.tape.activation(c.p(0), act, 0.8f); });
  expect_invariant("softmax", s, [](Case& c, const Shapes&) { return c.tape.softmax(c.p(0)); });
  expect_invariant("log_softmax", s,
                   [](Case& c, const Shapes&) { return c.tape.log_softmax(c.p(0)); });
  // Mask: a view thresholded through clamp/relu would be differentiable; use a 0/1 view instead.
  std::vector<float> mask(static_cast<size_t>(kR) * kC);
  for (size_t i = 0; i < mask.size(); ++i) mask[i] = (i * 7) % 5 == 0 ? 0.0f : 1.0f;
  for (int k = 0; k < 2; ++k) {
    const bool log = k == 1;
    SCOPED_TRACE(log ? "masked log_softmax" : "masked softmax");
    std::vector<float> ref;
    for (int off = 0; off < kOffsets; ++off) {
      Case c(Shapes{{{kR, kC}}, {}}, off, 3, false);
      Shifted m(mask, off);
      c.tape.reset();
      Var mv = c.tape.view(m.data(), kR, kC);
      Var y = log ? c.tape.log_softmax(c.p(0), mv) : c.tape.softmax(c.p(0), mv);
      Var loss =
          c.tape.sum(c.tape.mul(c.tape.clamp(y, -50.0f, 50.0f), c.tape.add_scalar(mv, 0.5f)));
      c.tape.backward(loss);
      std::vector<float> got = c.grads();
      got.push_back(c.tape.scalar(loss));
      if (off == 0)
        ref = got;
      else
        EXPECT_TRUE(same_bits(ref, got)) << "offset " << off << ": " << first_difference(ref, got);
    }
  }
}

TEST(AlignmentInvariance, ShapeAndSegmentOps) {
  static const std::vector<int32_t> rows = {3, 0, 36, 5, 5, 12, 30, 1, 2, 9, 17};
  static const std::vector<int32_t> cols = [] {
    std::vector<int32_t> v(kR);
    for (int i = 0; i < kR; ++i) v[static_cast<size_t>(i)] = (i * 5) % kC;
    return v;
  }();
  static const std::vector<int32_t> seg = [] {
    std::vector<int32_t> v(kR);
    for (int i = 0; i < kR; ++i) v[static_cast<size_t>(i)] = (i * 3) % 7;
    return v;
  }();
  Shapes s{{{kR, kC}, {kR, 9}}, {}};
  expect_invariant("concat", s, [](Case& c, const Shapes&) {
    return c.tape.concat_cols({c.p(0), c.p(1)});
  });
  expect_invariant("slice", s,
                   [](Case& c, const Shapes&) { return c.tape.slice_cols(c.p(0), 3, 17); });
  expect_invariant("gather", s,
                   [](Case& c, const Shapes&) { return c.tape.gather_rows(c.p(0), rows); });
  expect_invariant("scatter", s,
                   [](Case& c, const Shapes&) { return c.tape.scatter_add_rows(c.p(0), seg, 7); });
  expect_invariant("select", s,
                   [](Case& c, const Shapes&) { return c.tape.select_cols(c.p(0), cols); });
  expect_invariant("segment_sum", s,
                   [](Case& c, const Shapes&) { return c.tape.segment_sum(c.p(0), seg, 7); });
  expect_invariant("segment_mean", s,
                   [](Case& c, const Shapes&) { return c.tape.segment_mean(c.p(0), seg, 8); });
  expect_invariant("segment_softmax", s,
                   [](Case& c, const Shapes&) { return c.tape.segment_softmax(c.p(0), seg, 7); });
  expect_invariant("detach", s, [](Case& c, const Shapes&) {
    return c.tape.mul(c.tape.detach(c.p(0)), c.tape.tanh(c.p(0)));
  });
}

TEST(AlignmentInvariance, ElementwiseOps) {
  Shapes s{{{kR, kC}, {kR, kC}, {kR, 1}}, {{kR, kC}}};
  expect_invariant("add", s, [](Case& c, const Shapes&) { return c.tape.add(c.p(0), c.p(1)); });
  expect_invariant("sub", s,
                   [](Case& c, const Shapes& sh) { return c.tape.sub(c.p(0), c.v(0, sh)); });
  expect_invariant("mul", s, [](Case& c, const Shapes&) { return c.tape.mul(c.p(0), c.p(1)); });
  expect_invariant("mul_col", s,
                   [](Case& c, const Shapes&) { return c.tape.mul_col(c.p(0), c.p(2)); });
  expect_invariant("scale", s, [](Case& c, const Shapes&) { return c.tape.scale(c.p(0), 0.37f); });
  expect_invariant("add_scalar", s,
                   [](Case& c, const Shapes&) { return c.tape.add_scalar(c.p(0), 0.37f); });
  expect_invariant("exp", s, [](Case& c, const Shapes&) { return c.tape.exp(c.p(0)); });
  expect_invariant("exp view", s, [](Case& c, const Shapes& sh) {
    return c.tape.mul(c.p(0), c.tape.exp(c.v(0, sh)));
  });
  expect_invariant("log", s, [](Case& c, const Shapes&) { return c.tape.log(c.tape.exp(c.p(0))); });
  expect_invariant("log view", s, [](Case& c, const Shapes& sh) {
    return c.tape.mul(c.p(0), c.tape.log(c.tape.add_scalar(c.tape.exp(c.v(0, sh)), 0.1f)));
  });
  expect_invariant("clamp", s,
                   [](Case& c, const Shapes&) { return c.tape.clamp(c.p(0), -0.5f, 0.8f); });
  expect_invariant("minimum", s,
                   [](Case& c, const Shapes&) { return c.tape.minimum(c.p(0), c.p(1)); });
  expect_invariant("maximum", s,
                   [](Case& c, const Shapes& sh) { return c.tape.maximum(c.p(0), c.v(0, sh)); });
}

TEST(AlignmentInvariance, LossesAndDistributions) {
  static const std::vector<int32_t> labels = [] {
    std::vector<int32_t> v(kR);
    for (int i = 0; i < kR; ++i) v[static_cast<size_t>(i)] = (i * 11) % 5;
    return v;
  }();
  Shapes s{{{kR, 5}, {kR, 5}}, {}};
  expect_invariant("cross_entropy", s,
                   [](Case& c, const Shapes&) { return c.tape.cross_entropy(c.p(0), labels); });
  expect_invariant("log_prob", s, [](Case& c, const Shapes&) {
    return c.tape.categorical_log_prob(c.p(0), labels);
  });
  expect_invariant("entropy", s,
                   [](Case& c, const Shapes&) { return c.tape.categorical_entropy(c.p(0)); });
  auto key = rng::StreamKey::make(5, rng::stream_id("test.align.noise"), 0, 0);
  expect_invariant("gumbel soft", s, [key](Case& c, const Shapes&) {
    return c.tape.gumbel_softmax(c.p(0), 0.7f, false, key);
  });
  expect_invariant("gumbel hard", s, [key](Case& c, const Shapes&) {
    return c.tape.gumbel_softmax(c.p(0), 0.7f, true, key);
  });
  expect_invariant("gaussian_sample", s, [key](Case& c, const Shapes&) {
    return c.tape.gaussian_sample(c.p(0), c.p(1), key);
  });
  expect_invariant("gaussian_kl", s,
                   [](Case& c, const Shapes&) { return c.tape.gaussian_kl_std(c.p(0), c.p(1)); });
}

// ---------------------------------------------------------------- modules

MlpConfig mlp_config(Act act) {
  MlpConfig m;
  m.in = 18;
  m.hidden = {64, 64};
  m.out = 5;
  m.act = act;
  return m;
}

TEST(AlignmentInvariance, MlpForwardBackwardAndInfer) {
  for (Act act : {Act::kRelu, Act::kTanh}) {
    SCOPED_TRACE(static_cast<int>(act));
    const int rows = 192;
    const auto x = random_floats(static_cast<size_t>(rows) * 18, 11);
    std::vector<float> ref;
    for (int k = 0; k < kOffsets; ++k) {
      Junk junk(k);
      ParamStore<float> store;
      auto key = rng::StreamKey::make(3, rng::stream_id("test.mlp"), 0, 0);
      LayerNorm<float> ln(store, "ln", 18);
      Mlp<float> mlp(store, "mlp", mlp_config(act), key);
      std::copy_n(random_floats(18, 12, 0.5, 1.5).data(), 18, ln.gamma.value().data());
      std::copy_n(random_floats(18, 13).data(), 18, ln.beta.value().data());
      store.zero_grad();
      Shifted xs(x, k);
      Tape<float> tape;
      Var y = mlp.forward(tape, ln.forward(tape, tape.view(xs.data(), rows, 18)));
      Var loss = tape.mean(tape.categorical_entropy(y));
      tape.backward(loss);
      std::vector<float> got(store.grads(), store.grads() + store.size());
      got.push_back(tape.scalar(loss));
      // Forward-only paths with inputs and outputs off a 64-byte boundary.
      Shifted normed(std::vector<float>(x.size()), (k + 9) % kOffsets);
      ln.infer(CMatMap<float>(xs.data(), rows, 18), MatMap<float>(normed.data(), rows, 18));
      got.insert(got.end(), normed.data(), normed.data() + x.size());
      Workspace<float> ws;
      CMatMap<float> out = mlp.infer(CMatMap<float>(normed.data(), rows, 18), ws);
      got.insert(got.end(), out.data(), out.data() + out.size());
      Shifted lin(std::vector<float>(static_cast<size_t>(rows) * 64), (k + 3) % kOffsets);
      mlp.layers()[0].infer(CMatMap<float>(xs.data(), rows, 18),
                            MatMap<float>(lin.data(), rows, 64),
                            act == Act::kRelu ? Act::kSigmoid : act);
      got.insert(got.end(), lin.data(), lin.data() + static_cast<size_t>(rows) * 64);
      if (k == 0) {
        ref = got;
        continue;
      }
      EXPECT_TRUE(same_bits(ref, got)) << "offset " << k << ": " << first_difference(ref, got);
    }
  }
}

TEST(AlignmentInvariance, GruAndConvModules) {
  const int rows = 41, in = 24, hid = 20;
  const auto x = random_floats(static_cast<size_t>(rows) * in, 21);
  const auto h = random_floats(static_cast<size_t>(rows) * hid, 22);
  std::vector<float> ref;
  for (int k = 0; k < kOffsets; ++k) {
    Junk junk(k);
    ParamStore<float> store;
    auto key = rng::StreamKey::make(4, rng::stream_id("test.gru"), 0, 0);
    GruCell<float> gru(store, "gru", in, hid, key);
    Conv1dEncoderConfig cc;
    cc.in_channels = 3;
    cc.length = 8;
    cc.layers = {{6, 3, 1, 1}, {4, 3, 2, 0}};
    cc.act = Act::kElu;
    cc.out = 7;
    cc.out_act = Act::kTanh;
    Conv1dEncoder<float> conv(store, "conv", cc, key);
    store.zero_grad();
    Shifted xs(x, k), hs(h, (k + 5) % kOffsets);
    Tape<float> tape;
    Var xv = tape.view(xs.data(), rows, in);
    Var hn = gru.forward(tape, xv, tape.view(hs.data(), rows, hid));
    Var e = conv.forward(tape, xv);
    Var loss = tape.add(tape.mean(tape.tanh(hn)), tape.sum(tape.sigmoid(e)));
    tape.backward(loss);
    std::vector<float> got(store.grads(), store.grads() + store.size());
    got.push_back(tape.scalar(loss));
    Workspace<float> ws;
    Shifted hout(std::vector<float>(h.size()), (k + 7) % kOffsets);
    gru.infer(CMatMap<float>(xs.data(), rows, in), CMatMap<float>(hs.data(), rows, hid),
              MatMap<float>(hout.data(), rows, hid), ws);
    got.insert(got.end(), hout.data(), hout.data() + h.size());
    CMatMap<float> ce = conv.infer(CMatMap<float>(xs.data(), rows, in), ws);
    got.insert(got.end(), ce.data(), ce.data() + ce.size());
    if (k == 0) {
      ref = got;
      continue;
    }
    EXPECT_TRUE(same_bits(ref, got)) << "offset " << k << ": " << first_difference(ref, got);
  }
}

TEST(AlignmentInvariance, CategoricalSamplingAndArgmax) {
  const int rows = 97, a = 5;
  const auto logits = random_floats(static_cast<size_t>(rows) * a, 31, -3.0, 3.0);
  std::vector<int32_t> ref_s, ref_g;
  for (int k = 0; k < kOffsets; ++k) {
    Shifted l(logits, k);
    CMatMap<float> lm(l.data(), rows, a);
    std::vector<int32_t> s(rows), g(rows);
    categorical_sample<float>(lm, nullptr, rng::StreamKey::make(2, rng::stream_id("t"), 0, 0), 0,
                              s);
    categorical_argmax<float>(lm, nullptr, g);
    if (k == 0) {
      ref_s = s;
      ref_g = g;
      continue;
    }
    EXPECT_EQ(ref_s, s) << "offset " << k;
    EXPECT_EQ(ref_g, g) << "offset " << k;
  }
}

// ---------------------------------------------------------------- optimisers

template <class Opt, class Cfg>
void expect_optimiser_invariant(const std::string& what, Cfg cfg, double clip) {
  SCOPED_TRACE(what);
  const size_t n = 1000;
  std::vector<float> ref;
  for (int k = 0; k < kOffsets; ++k) {
    Junk junk(k);
    ParamStore<float> store;
    Param<float> p = store.add("w", 40, 25);
    std::copy_n(random_floats(n, 41).data(), n, p.value().data());
    Opt opt(store, cfg);
    std::vector<float> got;
    for (int step = 0; step < 5; ++step) {
      auto g = random_floats(n, 50 + static_cast<uint64_t>(step), -3.0, 3.0);
      store.zero_grad();
      std::copy(g.begin(), g.end(), p.grad().data());
      double norm = clip > 0 ? clip_grad_norm(store, clip) : grad_norm(store);
      got.push_back(static_cast<float>(norm));
      got.push_back(static_cast<float>(norm - static_cast<float>(norm)));
      opt.step(step % 2 == 0 ? 1.0f : 0.75f);
    }
    got.insert(got.end(), p.value().data(), p.value().data() + n);
    if (k == 0) {
      ref = got;
      continue;
    }
    EXPECT_TRUE(same_bits(ref, got)) << "offset " << k << ": " << first_difference(ref, got);
  }
}

TEST(AlignmentInvariance, OptimiserStepsAndGradClipping) {
  AdamConfig adam;
  adam.lr = 3e-3;
  adam.weight_decay = 0.01;
  expect_optimiser_invariant<Adam<float>>("adam (l2), clip", adam, 0.5);
  expect_optimiser_invariant<Adam<float>>("adam, no clip", AdamConfig{}, 0.0);
  expect_optimiser_invariant<AdamW<float>>("adamw", adam, 0.5);
  RmspropConfig rms;
  rms.centered = true;
  rms.momentum = 0.9;
  rms.weight_decay = 0.001;
  expect_optimiser_invariant<Rmsprop<float>>("rmsprop centered momentum", rms, 1.0);
  expect_optimiser_invariant<Rmsprop<float>>("rmsprop", RmspropConfig{}, 0.0);
}

}  // namespace
}  // namespace mf::nn
