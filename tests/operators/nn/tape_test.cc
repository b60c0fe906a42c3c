#include "operators/nn/tape.h"

#include <gtest/gtest.h>

#include <thread>

#include "tests/operators/nn/test_util.h"

namespace mf::nn {
namespace {

using testing::grad_check;
using testing::random_int;
using testing::random_mat;
using Md = Mat<double>;

const int kRows[] = {0, 1, 2, 5};

TEST(TapeGrad, MatmulAllTransposes) {
  for (int n : kRows)
    for (int ta = 0; ta < 2; ++ta)
      for (int tb = 0; tb < 2; ++tb) {
        int k = random_int(1, n, 1, 5), m = random_int(2, n, 1, 4);
        Md a = ta ? random_mat<double>(k, n, 3) : random_mat<double>(n, k, 3);
        Md b = tb ? random_mat<double>(m, k, 4) : random_mat<double>(k, m, 4);
        grad_check("matmul", {a, b},
                   [&](auto& t, auto& v) { return t.matmul(v[0], v[1], ta, tb); });
      }
}

TEST(TapeGrad, AddBiasAndLinearWithEveryActivation) {
  for (int n : kRows) {
    int in = random_int(3, n, 1, 6), out = random_int(4, n, 1, 6);
    Md x = random_mat<double>(n, in, 5), w = random_mat<double>(in, out, 6),
       b = random_mat<double>(1, out, 7);
    grad_check(
        "add_bias", {x.leftCols(in), b.leftCols(in > out ? out : out)}, [&](auto& t, auto& v) {
          auto xx = t.matmul(
              v[0],
              t.input(w.template cast<typename std::decay_t<decltype(t.value(v[0]))>::Scalar>()));
          return t.add_bias(xx, v[1]);
        });
    for (Act act : {Act::kNone, Act::kRelu, Act::kTanh, Act::kSigmoid, Act::kElu}) {
      grad_check("linear", {x, w, b},
                 [&](auto& t, auto& v) { return t.linear(v[0], v[1], v[2], act); });
      grad_check("linear no bias", {x, w},
                 [&](auto& t, auto& v) { return t.linear(v[0], v[1], Var{}, act); });
      grad_check("activation", {x}, [&](auto& t, auto& v) { return t.activation(v[0], act, 0.7); });
    }
  }
}

TEST(TapeGrad, SoftmaxAndLogSoftmaxWithAndWithoutMask) {
  for (int n : kRows) {
    int c = random_int(8, n, 1, 6);
    Md x = random_mat<double>(n, c, 8, -3, 3);
    Md mask = (random_mat<double>(n, c, 9, 0, 1).array() > 0.3).cast<double>();
    grad_check("softmax", {x}, [&](auto& t, auto& v) { return t.softmax(v[0]); });
    grad_check("log_softmax", {x}, [&](auto& t, auto& v) { return t.log_softmax(v[0]); });
    grad_check("masked softmax", {x}, [&](auto& t, auto& v) {
      return t.softmax(
          v[0], t.input(mask.cast<typename std::decay_t<decltype(t.value(v[0]))>::Scalar>()));
    });
    grad_check("masked log_softmax", {x}, [&](auto& t, auto& v) {
      return t.exp(t.log_softmax(
          v[0], t.input(mask.cast<typename std::decay_t<decltype(t.value(v[0]))>::Scalar>())));
    });
  }
}

TEST(TapeGrad, Conv1dOverGeometries) {
  struct G {
    int cin, len, cout, k, s, p;
  };
  for (G g : {G{1, 18, 4, 3, 1, 1}, G{2, 7, 3, 3, 2, 0}, G{3, 5, 2, 2, 1, 2}, G{1, 4, 1, 4, 3, 0}})
    for (int n : kRows)
      for (Act act : {Act::kNone, Act::kTanh}) {
        Conv1dShape s{g.cin, g.len, g.cout, g.k, g.s, g.p};
        Md x = random_mat<double>(n, g.cin * g.len, 10),
           w = random_mat<double>(g.k * g.cin, g.cout, 11), b = random_mat<double>(1, g.cout, 12);
        grad_check("conv1d", {x, w, b},
                   [&](auto& t, auto& v) { return t.conv1d(v[0], v[1], v[2], s, act); });
      }
}

TEST(Tape, Conv1dMatchesDirectSum) {
  Conv1dShape s{2, 6, 3, 3, 2, 1};
  Md x = random_mat<double>(2, 12, 1), w = random_mat<double>(6, 3, 2),
     b = random_mat<double>(1, 3, 3);
  Tape<double> t;
  Var y = t.conv1d(t.input(x), t.input(w), t.input(b), s);
  ASSERT_EQ(t.cols(y), s.out_length() * 3);
  for (int i = 0; i < 2; ++i)
    for (int o = 0; o < s.out_length(); ++o)
      for (int co = 0; co < 3; ++co) {
        double ref = b(0, co);
        for (int k = 0; k < 3; ++k) {
          int li = o * 2 - 1 + k;
          if (li < 0 || li >= 6) continue;
          for (int ci = 0; ci < 2; ++ci) ref += x(i, li * 2 + ci) * w(k * 2 + ci, co);
        }
        EXPECT_NEAR(t.value(y)(i, o * 3 + co), ref, 1e-12);
      }
}

TEST(TapeGrad, LayerNorm) {
  for (int n : kRows) {
    int c = random_int(13, n, 1, 7);
    Md x = random_mat<double>(n, c, 14), g = random_mat<double>(1, c, 15),
       b = random_mat<double>(1, c, 16);
    grad_check(
        "layer_norm", {x, g, b}, [&](auto& t, auto& v) { return t.layer_norm(v[0], v[1], v[2]); },
        7, 2e-6);
    grad_check(
        "layer_norm plain", {x}, [&](auto& t, auto& v) { return t.layer_norm(v[0], Var{}, Var{}); },
        7, 2e-6);
  }
}

TEST(TapeGrad, ConcatSliceGatherScatterSelect) {
  for (int n : kRows) {
    Md a = random_mat<double>(n, 2, 17), b = random_mat<double>(n, 3, 18);
    grad_check("concat", {a, b}, [&](auto& t, auto& v) {
      return t.concat_cols({v[0], v[1], v[0]});
    });
    grad_check("slice", {b}, [&](auto& t, auto& v) { return t.slice_cols(v[0], 1, 2); });
    std::vector<int32_t> idx;
    for (int i = 0; i < n + 3; ++i) idx.push_back(n ? random_int(19, i, 0, n - 1) : 0);
    if (n == 0) idx.clear();
    grad_check("gather", {b}, [&](auto& t, auto& v) { return t.gather_rows(v[0], idx); });
    std::vector<int32_t> dst;
    for (int i = 0; i < n; ++i) dst.push_back(random_int(20, i, 0, 3));
    grad_check("scatter_add", {b},
               [&](auto& t, auto& v) { return t.scatter_add_rows(v[0], dst, 4); });
    std::vector<int32_t> cols;
    for (int i = 0; i < n; ++i) cols.push_back(random_int(21, i, 0, 2));
    grad_check("select_cols", {b}, [&](auto& t, auto& v) { return t.select_cols(v[0], cols); });
  }
}

TEST(TapeGrad, SegmentOpsWithVariableNeighbourCounts) {
  for (int e : {0, 1, 3, 9}) {
    std::vector<int32_t> seg;
    for (int i = 0; i < e; ++i) seg.push_back(random_int(22, i, 0, 3));  // segment 4 stays empty
    Md x = random_mat<double>(e, 3, 23, -2, 2);
    grad_check("segment_sum", {x}, [&](auto& t, auto& v) { return t.segment_sum(v[0], seg, 5); });
    grad_check("segment_mean", {x}, [&](auto& t, auto& v) { return t.segment_mean(v[0], seg, 5); });
    grad_check("segment_softmax", {x},
               [&](auto& t, auto& v) { return t.segment_softmax(v[0], seg, 5); });
  }
}

TEST(Tape, SegmentSoftmaxSumsToOnePerSegmentAndMeanOfEmptyIsZero) {
  std::vector<int32_t> seg = {0, 2, 0, 0, 2};
  Md x = random_mat<double>(5, 2, 24, -3, 3);
  Tape<double> t;
  Var xs = t.input(x);
  Var s = t.segment_softmax(xs, seg, 3);
  Var m = t.segment_mean(xs, seg, 3);
  for (int c = 0; c < 2; ++c) {
    EXPECT_NEAR(t.value(s)(0, c) + t.value(s)(2, c) + t.value(s)(3, c), 1.0, 1e-12);
    EXPECT_NEAR(t.value(s)(1, c) + t.value(s)(4, c), 1.0, 1e-12);
    EXPECT_EQ(t.value(m)(1, c), 0.0);
    EXPECT_NEAR(t.value(m)(2, c), 0.5 * (x(1, c) + x(4, c)), 1e-12);
  }
}

TEST(TapeGrad, ElementwiseOps) {
  for (int n : kRows) {
    Md a = random_mat<double>(n, 3, 25, -2, 2), b = random_mat<double>(n, 3, 26, -2, 2);
    Md pos = random_mat<double>(n, 3, 27, 0.2, 3), col = random_mat<double>(n, 1, 28);
    grad_check("add", {a, b}, [](auto& t, auto& v) { return t.add(v[0], v[1]); });
    grad_check("sub", {a, b}, [](auto& t, auto& v) { return t.sub(v[0], v[1]); });
    grad_check("mul", {a, b}, [](auto& t, auto& v) { return t.mul(v[0], v[1]); });
    grad_check("mul self", {a}, [](auto& t, auto& v) { return t.mul(v[0], v[0]); });
    grad_check("mul_col", {a, col}, [](auto& t, auto& v) { return t.mul_col(v[0], v[1]); });
    grad_check("scale", {a}, [](auto& t, auto& v) { return t.scale(v[0], -1.7); });
    grad_check("add_scalar", {a}, [](auto& t, auto& v) { return t.add_scalar(v[0], 0.3); });
    grad_check("exp", {a}, [](auto& t, auto& v) { return t.exp(v[0]); });
    grad_check("log", {pos}, [](auto& t, auto& v) { return t.log(v[0]); });
    grad_check("clamp", {a}, [](auto& t, auto& v) { return t.clamp(v[0], -0.8, 0.9); });
    grad_check("minimum", {a, b}, [](auto& t, auto& v) { return t.minimum(v[0], v[1]); });
    grad_check("maximum", {a, b}, [](auto& t, auto& v) { return t.maximum(v[0], v[1]); });
  }
}

TEST(TapeGrad, ReductionsAndLosses) {
  for (int n : kRows) {
    Md a = random_mat<double>(n, 4, 29, -3, 3), b = random_mat<double>(n, 4, 30, -3, 3);
    grad_check("sum", {a}, [](auto& t, auto& v) { return t.sum(v[0]); });
    grad_check("mean", {a}, [](auto& t, auto& v) { return t.mean(v[0]); });
    grad_check("sum_rows", {a}, [](auto& t, auto& v) { return t.sum_rows(v[0]); });
    grad_check("sum_cols", {a}, [](auto& t, auto& v) { return t.sum_cols(v[0]); });
    grad_check("mse", {a, b}, [](auto& t, auto& v) { return t.mse_loss(v[0], v[1]); });
    grad_check("huber", {a, b}, [](auto& t, auto& v) { return t.huber_loss(v[0], v[1], 0.8); });
    std::vector<int32_t> labels;
    for (int i = 0; i < n; ++i) labels.push_back(random_int(31, i, 0, 3));
    grad_check("cross_entropy", {a},
               [&](auto& t, auto& v) { return t.cross_entropy(v[0], labels); });
  }
}

TEST(Tape, HuberMatchesDefinition) {
  Md p(1, 3), q(1, 3);
  p << 0.0, 2.0, -1.0;
  q << 0.5, 0.0, -1.2;
  Tape<double> t;
  Var l = t.huber_loss(t.input(p), t.input(q), 1.0);
  double ref = (0.5 * 0.25 + (2.0 - 0.5) + 0.5 * 0.04) / 3.0;
  EXPECT_NEAR(t.scalar(l), ref, 1e-12);
}

TEST(TapeGrad, CategoricalLogProbAndEntropyWithMask) {
  for (int n : kRows) {
    Md x = random_mat<double>(n, 5, 32, -2, 2);
    Md mask = (random_mat<double>(n, 5, 33, 0, 1).array() > 0.4).cast<double>();
    std::vector<int32_t> act;
    for (int i = 0; i < n; ++i) {
      int a = random_int(34, i, 0, 4);
      bool any = mask.row(i).sum() > 0;
      while (any && mask(i, a) == 0) a = (a + 1) % 5;
      act.push_back(a);
    }
    using F = float;
    (void)sizeof(F);
    grad_check("log_prob", {x},
               [&](auto& t, auto& v) { return t.categorical_log_prob(v[0], act); });
    grad_check("entropy", {x}, [&](auto& t, auto& v) { return t.categorical_entropy(v[0]); });
    grad_check("masked log_prob", {x}, [&](auto& t, auto& v) {
      using T = typename std::decay_t<decltype(t.value(v[0]))>::Scalar;
      return t.categorical_log_prob(v[0], act, t.input(mask.cast<T>()));
    });
    grad_check("masked entropy", {x}, [&](auto& t, auto& v) {
      using T = typename std::decay_t<decltype(t.value(v[0]))>::Scalar;
      return t.categorical_entropy(v[0], t.input(mask.cast<T>()));
    });
  }
}

TEST(Tape, MaskedEntropyOfUniformAllowedSetIsLogCount) {
  Md x = Md::Zero(2, 4), mask(2, 4);
  mask << 1, 0, 1, 1, 0, 0, 0, 0;  // the second row has nothing allowed: treated as unmasked
  Tape<double> t;
  Var h = t.categorical_entropy(t.input(x), t.input(mask));
  EXPECT_NEAR(t.value(h)(0, 0), std::log(3.0), 1e-12);
  EXPECT_NEAR(t.value(h)(1, 0), std::log(4.0), 1e-12);
  std::vector<int32_t> a = {1, 2};
  Var lp = t.categorical_log_prob(t.input(x), a, t.input(mask));
  EXPECT_TRUE(std::isinf(t.value(lp)(0, 0)));
  EXPECT_NEAR(t.value(lp)(1, 0), -std::log(4.0), 1e-12);
}

TEST(TapeGrad, GumbelSoftmaxSoftAndStraightThrough) {
  auto key = rng::StreamKey::make(1, rng::stream_id("test.gumbel"), 0, 0);
  for (int n : kRows) {
    Md x = random_mat<double>(n, 4, 35, -1, 1);
    grad_check("gumbel soft", {x},
               [&](auto& t, auto& v) { return t.gumbel_softmax(v[0], 0.7, false, key); });
    // The hard value is one-hot; its gradient is the soft sample's: compare through the tape.
    Tape<double> t;
    Var xs = t.leaf(x);
    Var hard = t.gumbel_softmax(xs, 0.7, true, key);
    for (int i = 0; i < n; ++i) {
      EXPECT_EQ(t.value(hard).row(i).sum(), 1.0);
      EXPECT_EQ(t.value(hard).row(i).maxCoeff(), 1.0);
    }
    Md w = random_mat<double>(n, 4, 36);
    t.backward(t.sum(t.mul(hard, t.input(w))));
    Md g_hard = t.grad(xs);
    t.reset();
    xs = t.leaf(x);
    Var soft = t.gumbel_softmax(xs, 0.7, false, key);
    t.backward(t.sum(t.mul(soft, t.input(w))));
    EXPECT_TRUE(g_hard.isApprox(t.grad(xs), 1e-12) || n == 0);
  }
}

// Rows drawn with explicit ids reproduce, in any order, the noise each row had when drawn in
// place (acting at step t over all rows of a batch vs. an update over a shuffled minibatch).
TEST(Tape, GumbelSoftmaxWithRowIdsReproducesTheActingNoiseInAnyOrder) {
  auto key = rng::StreamKey::make(9, rng::stream_id("test.gumbel.ids"), 3, 0);
  const int steps = 3, rows = 6, C = 5;  // 6 rows (E * N) per step
  Md logits = random_mat<double>(steps * rows, C, 41, -2, 2);
  // Acting: step t draws its rows with ids t * rows + r, i.e. the offset variant.
  Md acted(steps * rows, C);
  for (int t = 0; t < steps; ++t) {
    Tape<double> tape;
    Var g = tape.gumbel_softmax(tape.input(logits.middleRows(t * rows, rows)), 0.8, true, key, 0,
                                static_cast<uint64_t>(t * rows));
    acted.middleRows(t * rows, rows) = tape.value(g);
  }
  // The update: a minibatch of rows from every step, shuffled, with their ids.
  const std::vector<int> pick = {13, 2, 7, 17, 0, 11, 5};
  std::vector<uint64_t> ids;
  Md mb(static_cast<int>(pick.size()), C);
  for (size_t k = 0; k < pick.size(); ++k) {
    ids.push_back(static_cast<uint64_t>(pick[k]));
    mb.row(static_cast<int>(k)) = logits.row(pick[k]);
  }
  Tape<double> tape;
  Var hard = tape.gumbel_softmax(tape.input(mb), 0.8, true, key, std::span<const uint64_t>(ids));
  Var soft = tape.gumbel_softmax(tape.input(mb), 0.8, false, key, std::span<const uint64_t>(ids));
  for (size_t k = 0; k < pick.size(); ++k) {
    EXPECT_EQ(tape.value(hard).row(static_cast<int>(k)), acted.row(pick[k])) << pick[k];
    int best = 0;
    tape.value(soft).row(static_cast<int>(k)).maxCoeff(&best);
    EXPECT_EQ(acted(pick[k], best), 1.0);  // the soft sample peaks where the hard one is 1
  }
  // Other ids, other noise.
  std::vector<uint64_t> shifted(ids);
  for (auto& id : shifted) id += 1000;
  Tape<double> other;
  Var h2 =
      other.gumbel_softmax(other.input(mb), 0.8, false, key, std::span<const uint64_t>(shifted));
  EXPECT_FALSE(other.value(h2).isApprox(tape.value(soft)));
}

TEST(TapeGrad, GumbelSoftmaxWithRowIds) {
  auto key = rng::StreamKey::make(1, rng::stream_id("test.gumbel"), 0, 0);
  Md x = random_mat<double>(5, 4, 43, -1, 1);
  const std::vector<uint64_t> ids = {40, 3, 17, 8, 99};
  grad_check("gumbel soft ids", {x}, [&](auto& t, auto& v) {
    return t.gumbel_softmax(v[0], 0.7, false, key, std::span<const uint64_t>(ids));
  });
}

TEST(TapeGrad, GaussianReparameterisationAndKl) {
  auto key = rng::StreamKey::make(2, rng::stream_id("test.gauss"), 0, 0);
  for (int n : kRows) {
    Md mu = random_mat<double>(n, 3, 37), lv = random_mat<double>(n, 3, 38, -1, 1);
    grad_check("gaussian_sample", {mu, lv},
               [&](auto& t, auto& v) { return t.gaussian_sample(v[0], v[1], key); });
    grad_check("gaussian_kl", {mu, lv},
               [&](auto& t, auto& v) { return t.gaussian_kl_std(v[0], v[1]); });
  }
}

TEST(Tape, GaussianSamplesHaveTheRequestedMoments) {
  auto key = rng::StreamKey::make(3, rng::stream_id("test.gauss"), 0, 0);
  const int n = 20000;
  Md mu = Md::Constant(n, 1, 1.5), lv = Md::Constant(n, 1, std::log(4.0));
  Tape<double> t;
  Var z = t.gaussian_sample(t.input(mu), t.input(lv), key);
  double m = t.value(z).mean();
  double var = (t.value(z).array() - m).square().mean();
  EXPECT_NEAR(m, 1.5, 0.05);  // 5 sigma of the sample mean is 0.07
  EXPECT_NEAR(var, 4.0, 0.25);
  Var kl = t.gaussian_kl_std(t.input(mu.topRows(1)), t.input(lv.topRows(1)));
  EXPECT_NEAR(t.scalar(kl), 0.5 * (4.0 + 2.25 - 1.0 - std::log(4.0)), 1e-12);
}

// Gumbel-Softmax hard samples follow softmax(logits); as tau falls the soft samples approach
// one-hot vectors whose mean still matches the distribution.
TEST(Tape, GumbelSoftmaxSamplesFollowTheSoftmaxAsTemperatureFalls) {
  const int n = 40000, c = 4;
  Md logits(1, c);
  logits << 1.0, 0.0, -0.5, 0.7;
  Md p = (logits.array() - logits.maxCoeff()).exp();
  p /= p.sum();
  Md x = logits.replicate(n, 1);
  double prev_gap = 2.0;
  for (double tau : {2.0, 1.0, 0.5, 0.1}) {
    auto key = rng::StreamKey::make(4, rng::stream_id("test.gumbel.stat"), 0, 0);
    Tape<double> t;
    Var hard = t.gumbel_softmax(t.input(x), tau, true, key);
    Var soft = t.gumbel_softmax(t.input(x), tau, false, key);
    Md freq = t.value(hard).colwise().mean();
    for (int j = 0; j < c; ++j) {
      double se = std::sqrt(p(0, j) * (1 - p(0, j)) / n);
      EXPECT_NEAR(freq(0, j), p(0, j), 5 * se) << "tau " << tau << " class " << j;
    }
    // Distance of the soft sample from its hard version shrinks with tau.
    double gap = (t.value(soft) - t.value(hard)).cwiseAbs().rowwise().sum().mean();
    EXPECT_LT(gap, prev_gap) << "tau " << tau;
    prev_gap = gap;
    if (tau == 0.1) {
      Md soft_mean = t.value(soft).colwise().mean();
      for (int j = 0; j < c; ++j) EXPECT_NEAR(soft_mean(0, j), p(0, j), 0.02);
      EXPECT_LT(gap, 0.1);
    }
  }
}

TEST(Tape, CategoricalSampleFrequenciesRespectMask) {
  const int n = 30000;
  Md logits(1, 3);
  logits << 0.2, 1.0, -0.3;
  Md x = logits.replicate(n, 1), mask = Md::Ones(n, 3);
  mask.col(1).setZero();
  std::vector<int32_t> a(n);
  auto key = rng::StreamKey::make(5, rng::stream_id("test.cat"), 0, 0);
  ConstRef<double> mref(mask);
  categorical_sample<double>(x, &mref, key, 0, a);
  double p0 = std::exp(0.2) / (std::exp(0.2) + std::exp(-0.3));
  int c0 = 0, c1 = 0;
  for (int v : a) {
    c0 += v == 0;
    c1 += v == 1;
  }
  EXPECT_EQ(c1, 0);
  EXPECT_NEAR(c0 / double(n), p0, 5 * std::sqrt(p0 * (1 - p0) / n));
  std::vector<int32_t> g(n);
  categorical_argmax<double>(x, &mref, g);
  EXPECT_EQ(g[0], 0);
  categorical_argmax<double>(x, nullptr, g);
  EXPECT_EQ(g[0], 1);
}

TEST(Tape, ResetReusesTheSameBuffers) {
  Tape<float> t;
  Mat<float> x = random_mat<float>(16, 8, 1), w = random_mat<float>(8, 4, 2);
  std::vector<const float*> first;
  for (int pass = 0; pass < 3; ++pass) {
    t.reset();
    Var a = t.input(x);
    Var h = t.linear(a, t.leaf(w), Var{}, Act::kRelu);
    Var l = t.mean(t.softmax(h));
    t.backward(l);
    std::vector<const float*> ptrs = {t.value(a).data(), t.value(h).data(), t.grad(h).data()};
    if (pass == 0)
      first = ptrs;
    else
      EXPECT_EQ(ptrs, first);
    EXPECT_EQ(t.size(), 5u);
  }
}

// Issue 13 row 19: an empty batch (0 rows) through a fresh tape, whose buffers for it are
// null: add_bias, activation and gather_rows copied 0 bytes from / to a null pointer (undefined
// behaviour that UBSan reports; the debug preset runs this under it).
TEST(Tape, EmptyBatchThroughAddBiasActivationAndGather) {
  for (int cols : {0, 3}) {
    Tape<float> t;
    Mat<float> x(0, cols), b = Mat<float>::Ones(1, cols);
    Var h = t.activation(t.add_bias(t.leaf(x), t.leaf(b)), Act::kTanh, 1.0f);
    Var g = t.gather_rows(h, std::vector<int32_t>{});
    Var l = t.mean(g);
    t.backward(l);
    EXPECT_EQ(t.value(g).rows(), 0);
    EXPECT_EQ(t.value(g).cols(), cols);
    EXPECT_EQ(t.value(l)(0, 0), 0.0f);
    EXPECT_EQ(t.grad(h).rows(), 0);
  }
}

TEST(Tape, ParamGradientsAccumulateIntoTheStoreOrAGradBuffer) {
  ParamStore<double> store;
  Param<double> w = store.add("w", 3, 2);
  w.value() = random_mat<double>(3, 2, 3);
  Md x = random_mat<double>(4, 3, 4);
  Tape<double> t;
  auto loss = [&] {
    t.reset();
    return t.sum(t.matmul(t.input(x), t.param(w)));
  };
  t.backward(loss());
  Md once = w.grad();
  t.backward(loss());
  EXPECT_TRUE(w.grad().isApprox(2 * once));
  // Analytic: d sum(x w) / dw = x^T 1.
  Md ref = x.transpose() * Md::Ones(4, 2);
  EXPECT_TRUE(once.isApprox(ref));
  GradBuffer<double> gb(store);
  t.backward(loss(), 1.0, &gb);
  EXPECT_TRUE(MatMap<double>(gb.data() + w.offset(), 3, 2).isApprox(ref));
  EXPECT_TRUE(w.grad().isApprox(2 * once));  // store untouched
}

// Row shards on separate tapes and gradient buffers, reduced in shard order, give the same bits
// whatever the number of threads, and match the full-batch gradient.
TEST(Tape, ShardedGradientsDoNotDependOnThreadCount) {
  ParamStore<float> store;
  Param<float> w = store.add("w", 6, 5), b = store.add("b", 1, 5);
  w.value() = random_mat<float>(6, 5, 5);
  b.value() = random_mat<float>(1, 5, 6);
  const int n = 96, block = 32, shards = n / block;
  Mat<float> x = random_mat<float>(n, 6, 7);
  std::vector<int32_t> labels(n);
  for (int i = 0; i < n; ++i) labels[i] = random_int(8, i, 0, 4);
  auto shard_grad = [&](int s, Tape<float>& t, GradBuffer<float>& g) {
    t.reset();
    g.zero();
    Var xs = t.input(x.middleRows(s * block, block));
    Var logits = t.linear(xs, t.param(w), t.param(b), Act::kTanh);
    Var l = t.cross_entropy(logits, std::span<const int32_t>(labels).subspan(s * block, block));
    t.backward(l, float(block) / n, &g);
  };
  auto run = [&](int threads) {
    std::vector<Tape<float>> tapes(shards);
    std::vector<GradBuffer<float>> grads(shards, GradBuffer<float>(store));
    std::vector<std::thread> pool;
    for (int th = 0; th < threads; ++th)
      pool.emplace_back([&, th] {
        for (int s = th; s < shards; s += threads) shard_grad(s, tapes[s], grads[s]);
      });
    for (auto& p : pool) p.join();
    std::vector<const GradBuffer<float>*> order;
    for (auto& g : grads) order.push_back(&g);
    store.reduce_grads(order);
    return std::vector<float>(store.grads(), store.grads() + store.size());
  };
  std::vector<float> one = run(1), two = run(2), three = run(3);
  EXPECT_EQ(one, two);
  EXPECT_EQ(one, three);
  store.zero_grad();
  Tape<float> full;
  Var logits = full.linear(full.input(x), full.param(w), full.param(b), Act::kTanh);
  full.backward(full.cross_entropy(logits, labels));
  for (size_t i = 0; i < store.size(); ++i) EXPECT_NEAR(store.grads()[i], one[i], 1e-6);
}

TEST(Tape, DetachStopsTheGradientButKeepsTheValue) {
  Md x = random_mat<double>(3, 2, 40);
  Tape<double> t;
  Var a = t.leaf(x);
  Var d = t.detach(a);
  EXPECT_EQ(Md(t.value(d)), x);
  t.backward(t.sum(t.add(t.mul(d, d), a)));
  EXPECT_EQ(Md(t.grad(a)), Md::Ones(3, 2));
}

TEST(Tape, ShapeErrorsThrow) {
  Tape<double> t;
  Var a = t.input(Md::Zero(2, 3)), b = t.input(Md::Zero(2, 4));
  EXPECT_THROW(t.add(a, b), std::invalid_argument);
  EXPECT_THROW(t.matmul(a, b), std::invalid_argument);
  std::vector<int32_t> bad = {0, 5};
  EXPECT_THROW(t.gather_rows(a, bad), std::invalid_argument);
  EXPECT_THROW(t.backward(a), std::invalid_argument);
}

}  // namespace
}  // namespace mf::nn
