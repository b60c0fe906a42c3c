#include "operators/nn/modules.h"

#include <gtest/gtest.h>

#include "operators/nn/optim.h"
#include "tests/operators/nn/test_util.h"

namespace mf::nn {
namespace {

using testing::random_mat;
using Mf = Mat<float>;
using Md = Mat<double>;

rng::StreamKey key(uint64_t seed) {
  return rng::StreamKey::make(seed, rng::stream_id("nn.test.init"), 0, 0);
}

TEST(Init, OrthogonalIsOrthogonalWithGainForTallAndWideMatrices) {
  for (auto [r, c] : {std::pair{64, 16}, std::pair{16, 64}, std::pair{32, 32}}) {
    Md w(r, c);
    init_tensor<double>(MatMap<double>(w.data(), r, c), Init{InitKind::kOrthogonal, 2.0}, key(1));
    Md g = r >= c ? Md(w.transpose() * w) : Md(w * w.transpose());
    EXPECT_TRUE(g.isApprox(4.0 * Md::Identity(g.rows(), g.cols()), 1e-10)) << r << "x" << c;
  }
  Md a(8, 8), b(8, 8);
  init_tensor<double>(MatMap<double>(a.data(), 8, 8), Init{}, key(1));
  init_tensor<double>(MatMap<double>(b.data(), 8, 8), Init{}, key(2));
  EXPECT_FALSE(a.isApprox(b));
}

TEST(Init, XavierUniformStaysInItsBoundAndHasTheRightSpread) {
  const int r = 100, c = 200;
  Md w(r, c);
  init_tensor<double>(MatMap<double>(w.data(), r, c), Init{InitKind::kXavierUniform, 1.0}, key(3));
  double a = std::sqrt(6.0 / (r + c));
  EXPECT_LE(w.cwiseAbs().maxCoeff(), a);
  EXPECT_NEAR(w.array().square().mean(), a * a / 3.0, 0.05 * a * a / 3.0);
  init_tensor<double>(MatMap<double>(w.data(), r, c), Init{InitKind::kXavierNormal, 1.0}, key(3));
  EXPECT_NEAR(w.array().square().mean(), 2.0 / (r + c), 0.05 * 2.0 / (r + c));
}

TEST(Modules, InitDependsOnlyOnSeedAndNames) {
  ParamStore<float> a, b;
  Mlp<float> m1(a, "pi", MlpConfig{4, {8, 8}, 2}, key(5));
  Mlp<float> m2(b, "pi", MlpConfig{4, {8, 8}, 2}, key(5));
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(std::vector<float>(a.values(), a.values() + a.size()),
            std::vector<float>(b.values(), b.values() + b.size()));
  EXPECT_EQ(a.entries()[0].name, "pi.l0.w");
  EXPECT_EQ(a.entries()[0].offset % 16, 0u);
}

TEST(Modules, ForwardOnlyPathsMatchTheTape) {
  ParamStore<float> s;
  Mlp<float> mlp(s, "m", MlpConfig{18, {64, 32}, 5, Act::kTanh}, key(6));
  Conv1dEncoderConfig cc;
  cc.length = 18;
  cc.layers = {{8, 3, 1, 1}, {16, 3, 2, 1}};
  cc.out = 12;
  Conv1dEncoder<float> enc(s, "e", cc, key(7));
  GruCell<float> gru(s, "g", 7, 6, key(8));
  LayerNorm<float> ln(s, "ln", 9);
  for (int n : {0, 1, 33}) {
    Mf x = random_mat<float>(n, 18, 9), hx = random_mat<float>(n, 7, 10),
       h = random_mat<float>(n, 6, 11);
    Mf lx = random_mat<float>(n, 9, 12);
    Tape<float> t;
    Var y = mlp.forward(t, t.input(x));
    Var e = enc.forward(t, t.input(x));
    Var g = gru.forward(t, t.input(hx), t.input(h));
    Var l = ln.forward(t, t.input(lx));
    Workspace<float> ws;
    // The forward-only paths run the tape's operations in the tape's order: the same bits.
    EXPECT_EQ(Mf(mlp.infer(x, ws)), Mf(t.value(y)));
    EXPECT_EQ(Mf(enc.infer(x, ws)), Mf(t.value(e)));
    Mf hout(n, 6), lout(n, 9);
    gru.infer(hx, h, MatMap<float>(hout.data(), n, 6), ws);
    EXPECT_EQ(hout, Mf(t.value(g)));
    ln.infer(lx, MatMap<float>(lout.data(), n, 9));
    EXPECT_EQ(lout, Mf(t.value(l)));
    EXPECT_EQ(t.cols(e), 12);
  }
}

// Parameter gradients through whole modules (GRU, encoder, layer norm) against finite differences.
TEST(Modules, ParameterGradientsMatchFiniteDifferences) {
  ParamStore<double> s;
  Conv1dEncoderConfig cc;
  cc.length = 6;
  cc.layers = {{2, 3, 2, 1}};
  cc.out = 4;
  cc.act = Act::kElu;
  Conv1dEncoder<double> enc(s, "e", cc, key(13));
  LayerNorm<double> ln(s, "ln", 4);
  GruCell<double> gru(s, "g", 4, 3, key(14));
  for (size_t i = 0; i < s.size(); ++i)
    s.values()[i] += 0.01 * std::sin(double(i));  // break symmetry
  Md x = random_mat<double>(5, 6, 15), h = random_mat<double>(5, 3, 16),
     w = random_mat<double>(5, 3, 17);
  Tape<double> t;
  auto loss = [&] {
    t.reset();
    Var z = ln.forward(t, enc.forward(t, t.input(x)));
    Var h1 = gru.forward(t, z, t.input(h));
    Var h2 = gru.forward(t, z, h1);  // the same parameters twice
    return t.sum(t.mul(h2, t.input(w)));
  };
  s.zero_grad();
  t.backward(loss());
  std::vector<double> g(s.grads(), s.grads() + s.size());
  for (const auto& e : s.entries())
    for (int k = 0; k < e.rows * e.cols; ++k) {
      double* p = s.values() + e.offset + k;
      double old = *p;
      *p = old + 1e-6;
      double fp = t.scalar(loss());
      *p = old - 1e-6;
      double fm = t.scalar(loss());
      *p = old;
      double fd = (fp - fm) / 2e-6;
      ASSERT_NEAR(g[e.offset + k], fd, 1e-6 * (1 + std::abs(fd))) << e.name << " " << k;
    }
}

TEST(Learning, MlpFitsARegression) {
  ParamStore<float> s;
  Mlp<float> mlp(s, "f", MlpConfig{2, {32, 32}, 1, Act::kTanh}, key(20));
  Adam<float> opt(s, AdamConfig{3e-3});
  const int n = 256;
  Mf x = random_mat<float>(n, 2, 21, -2, 2), y(n, 1);
  for (int i = 0; i < n; ++i) y(i, 0) = std::sin(x(i, 0)) * std::cos(0.5f * x(i, 1));
  Tape<float> t;
  float first = 0, last = 0;
  for (int step = 0; step < 600; ++step) {
    t.reset();
    Var l = t.mse_loss(mlp.forward(t, t.view(x.data(), n, 2)), t.view(y.data(), n, 1));
    t.backward(l);
    opt.step();
    if (step == 0) first = t.scalar(l);
    last = t.scalar(l);
  }
  EXPECT_LT(last, 0.01f);
  EXPECT_LT(last, 0.05f * first);
}

TEST(Learning, MlpClassifiesThreeSpirals) {
  ParamStore<float> s;
  Mlp<float> mlp(s, "c", MlpConfig{2, {64, 64}, 3, Act::kRelu}, key(22));
  Adam<float> opt(s, AdamConfig{5e-3});
  const int n = 300;
  Mf x(n, 2);
  std::vector<int32_t> y(n);
  for (int i = 0; i < n; ++i) {
    int c = i % 3;
    float r = float(i / 3) / (n / 3), a = 4.0f * r + 2.094f * c;
    x(i, 0) = r * std::cos(a);
    x(i, 1) = r * std::sin(a);
    y[i] = c;
  }
  Tape<float> t;
  for (int step = 0; step < 800; ++step) {
    t.reset();
    t.backward(t.cross_entropy(mlp.forward(t, t.view(x.data(), n, 2)), y));
    double norm = clip_grad_norm(s, 5.0);
    ASSERT_TRUE(std::isfinite(norm));
    opt.step();
  }
  std::vector<int32_t> pred(n);
  categorical_argmax<float>(mlp.infer(x), nullptr, pred);
  int correct = 0;
  for (int i = 0; i < n; ++i) correct += pred[i] == y[i];
  EXPECT_GT(correct, 0.95 * n);
}

// Conv1d VAE: 18-D observation -> 16-D latent (Gaussian, reparameterised) -> decoder; recon + KL.
TEST(Learning, ConvVaeReducesItsReconstructionLoss) {
  ParamStore<float> s;
  Conv1dEncoderConfig cc;
  cc.length = 18;
  cc.layers = {{8, 3, 1, 1}, {16, 3, 2, 1}};
  cc.out = 32;  // mu | logvar
  Conv1dEncoder<float> enc(s, "vae.enc", cc, key(30));
  Mlp<float> dec(s, "vae.dec", MlpConfig{16, {64}, 18, Act::kRelu}, key(31));
  Adam<float> opt(s, AdamConfig{2e-3});
  // Observations on a low-dimensional manifold: smooth curves with 3 random parameters.
  const int n = 256;
  Mf params = random_mat<float>(n, 3, 32, -1, 1), obs(n, 18);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < 18; ++j)
      obs(i, j) = params(i, 0) * std::sin(0.35f * j + params(i, 1)) + 0.5f * params(i, 2);
  Tape<float> t;
  float first = 0, last = 0;
  for (int step = 0; step < 500; ++step) {
    t.reset();
    Var h = enc.forward(t, t.view(obs.data(), n, 18));
    Var mu = t.slice_cols(h, 0, 16), lv = t.slice_cols(h, 16, 16);
    auto k = rng::StreamKey::make(1, rng::stream_id("vae.eps"), 0, static_cast<uint64_t>(step));
    Var z = t.gaussian_sample(mu, lv, k);
    Var recon = t.mse_loss(dec.forward(t, z), t.view(obs.data(), n, 18));
    Var kl = t.mean(t.gaussian_kl_std(mu, lv));
    t.backward(t.add(recon, t.scale(kl, 1e-3f)));
    opt.step();
    if (step == 0) first = t.scalar(recon);
    last = t.scalar(recon);
  }
  EXPECT_LT(last, 0.25f * first) << "first " << first << " last " << last;
}

// Validation's memory estimate counts a network's tensors before building it: each module's
// count() must add what its constructor adds, and the store must hold exactly that (no spare
// capacity), so the estimate is the memory the process will use.
TEST(Modules, CountPredictsTheStoreEachModuleBuildsExactly) {
  ParamStore<float> store;
  ParamCount<float> count;
  Linear<float>(store, "a", 5, 7, Init{}, key(1));
  Linear<float>::count(count, 5, 7);
  Linear<float>(store, "b", 3, 17, Init{}, key(1), /*bias=*/false);
  Linear<float>::count(count, 3, 17, /*bias=*/false);
  MlpConfig m;
  m.in = 9;
  m.hidden = {33, 1, 20};
  m.out = 4;
  Mlp<float>(store, "m", m, key(1));
  Mlp<float>::count(count, m);
  LayerNorm<float>(store, "ln", 19);
  LayerNorm<float>::count(count, 19);
  GruCell<float>(store, "g", 6, 11, key(1));
  GruCell<float>::count(count, 6, 11);
  EXPECT_EQ(count.floats(), static_cast<int64_t>(store.size()));
  EXPECT_GT(store.size(), store.num_scalars());        // the padding is counted too
  EXPECT_EQ(store.allocated_bytes(), count.bytes(2));  // values and gradients, no spare capacity

  Adam<float> adam(store, AdamConfig{});
  EXPECT_EQ(adam.allocated_bytes(), count.bytes(2));
  RmspropConfig r;
  EXPECT_EQ(Rmsprop<float>(store, r).allocated_bytes(),
            count.bytes(Rmsprop<float>::state_copies(r)));
  r.centered = true;
  r.momentum = 0.9;
  EXPECT_EQ(Rmsprop<float>::state_copies(r), 3);
  EXPECT_EQ(Rmsprop<float>(store, r).allocated_bytes(), count.bytes(3));
}

TEST(Modules, CountSaturatesInsteadOfOverflowing) {
  ParamCount<float> c;
  c.add(int64_t{1} << 31, int64_t{1} << 31);  // 2^62 floats: fits
  EXPECT_EQ(c.floats(), int64_t{1} << 62);
  EXPECT_EQ(c.bytes(4), INT64_MAX);  // 2^66 bytes
  c.add(int64_t{1} << 31, int64_t{1} << 31);
  c.add(int64_t{1} << 31, int64_t{1} << 31);
  EXPECT_EQ(c.floats(), INT64_MAX);  // 3 * 2^62
  c.add(1, 1);
  EXPECT_EQ(c.floats(), INT64_MAX);
  ParamCount<float> d;
  d.add(int64_t{1} << 40, int64_t{1} << 40);  // the product overflows
  EXPECT_EQ(d.floats(), INT64_MAX);
}

}  // namespace
}  // namespace mf::nn
