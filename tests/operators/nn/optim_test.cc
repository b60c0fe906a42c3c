#include "operators/nn/optim.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "operators/nn/simd.h"

namespace mf::nn {
namespace {

// Hand-computed reference: the textbook form of each rule in double.
struct Ref {
  double p, m = 0, v = 0, buf = 0, ga = 0;
};

TEST(Adam, MatchesThePublishedRuleOnAHandComputedExample) {
  ParamStore<double> store;
  Param<double> w = store.add("w", 1, 3);
  w.value() << 1.0, -2.0, 0.5;
  AdamConfig cfg;
  cfg.lr = 0.1;
  Adam<double> adam(store, cfg);
  // Step 1 by hand: m = 0.1 g, v = 0.001 g^2, mhat = g, vhat = g^2, p -= lr g / (|g| + eps).
  w.grad() << 0.5, -1.0, 2.0;
  adam.step();
  EXPECT_NEAR(w.value()(0, 0), 1.0 - 0.1 * 0.5 / (0.5 + 1e-8), 1e-12);
  EXPECT_NEAR(w.value()(0, 1), -2.0 + 0.1 * 1.0 / (1.0 + 1e-8), 1e-12);
  EXPECT_NEAR(w.value()(0, 2), 0.5 - 0.1 * 2.0 / (2.0 + 1e-8), 1e-12);
  EXPECT_EQ(w.grad()(0, 0), 0.0);  // cleared in the same pass
  // Step 2, g = (0.1, 0.3, -1): m = 0.9*0.05 + 0.01 = 0.055, v = 0.999*0.00025 + 0.001*0.01.
  w.grad() << 0.1, 0.3, -1.0;
  adam.step();
  double m = 0.9 * 0.05 + 0.1 * 0.1, v = 0.999 * 0.001 * 0.25 + 0.001 * 0.01;
  double mhat = m / (1 - 0.81), vhat = v / (1 - 0.999 * 0.999);
  EXPECT_NEAR(w.value()(0, 0),
              (1.0 - 0.1 * 0.5 / (0.5 + 1e-8)) - 0.1 * mhat / (std::sqrt(vhat) + 1e-8), 1e-6);
  EXPECT_EQ(adam.steps(), 2);
}

TEST(Adam, AdamAndAdamWFollowTheirRulesOverManySteps) {
  for (bool decoupled : {false, true}) {
    for (bool use_float : {false, true}) {
      AdamConfig cfg;
      cfg.lr = 0.01;
      cfg.beta1 = 0.8;
      cfg.beta2 = 0.95;
      cfg.eps = 1e-6;
      cfg.weight_decay = 0.1;
      std::vector<Ref> ref = {{0.7}, {-0.3}, {1.5}, {0.0}};
      auto grad_at = [](int t, int i) { return std::sin(0.7 * t + i) * (i + 1); };
      auto check = [&](auto& store, auto& w, auto& opt) {
        for (int t = 1; t <= 20; ++t) {
          for (int i = 0; i < 4; ++i) {
            w.grad()(0, i) =
                static_cast<typename std::decay_t<decltype(w.grad())>::Scalar>(grad_at(t, i));
            Ref& r = ref[i];
            double g = grad_at(t, i);
            if (decoupled)
              r.p *= 1 - cfg.lr * cfg.weight_decay;
            else
              g += cfg.weight_decay * r.p;
            r.m = cfg.beta1 * r.m + (1 - cfg.beta1) * g;
            r.v = cfg.beta2 * r.v + (1 - cfg.beta2) * g * g;
            double mh = r.m / (1 - std::pow(cfg.beta1, t)), vh = r.v / (1 - std::pow(cfg.beta2, t));
            r.p -= cfg.lr * mh / (std::sqrt(vh) + cfg.eps);
          }
          opt.step();
          for (int i = 0; i < 4; ++i) ASSERT_NEAR(w.value()(0, i), ref[i].p, 1e-6) << "t " << t;
        }
        (void)store;
      };
      if (use_float) {
        ParamStore<float> s;
        Param<float> w = s.add("w", 1, 4);
        for (int i = 0; i < 4; ++i) w.value()(0, i) = static_cast<float>(ref[i].p);
        if (decoupled) {
          AdamW<float> opt(s, cfg);
          check(s, w, opt);
        } else {
          Adam<float> opt(s, cfg);
          check(s, w, opt);
        }
      } else {
        ParamStore<double> s;
        Param<double> w = s.add("w", 1, 4);
        for (int i = 0; i < 4; ++i) w.value()(0, i) = ref[i].p;
        if (decoupled) {
          AdamW<double> opt(s, cfg);
          check(s, w, opt);
        } else {
          Adam<double> opt(s, cfg);
          check(s, w, opt);
        }
      }
    }
  }
}

// The dispatched update loop (optim_kernels.cc) gives the same bytes on every SIMD target the
// machine has: float and double, L2 and decoupled decay and none, a size with a vector tail,
// many steps (so m and v differ from their first values).
TEST(Adam, EverySimdTargetGivesTheSameBytes) {
  const std::vector<std::string> targets = simd::available();
  ASSERT_FALSE(targets.empty());
  struct BestTargetAfterwards {
    ~BestTargetAfterwards() { (void)simd::use("best"); }
  } restore;
  auto run = [](auto zero, int decay_mode) {
    using T = decltype(zero);
    ParamStore<T> s;
    Param<T> w = s.add("w", 37, 29);  // 1,073 parameters: no vector width divides it
    for (int i = 0; i < 37 * 29; ++i) w.value().data()[i] = static_cast<T>(std::sin(0.37 * i));
    AdamConfig cfg;
    cfg.lr = 3e-3;
    cfg.weight_decay = decay_mode == 0 ? 0.0 : 0.05;
    cfg.decoupled_weight_decay = decay_mode == 2;
    Adam<T> opt(s, cfg);
    for (int t = 0; t < 25; ++t) {
      for (int i = 0; i < 37 * 29; ++i)
        w.grad().data()[i] = static_cast<T>(std::cos(0.11 * i + t) * (1 + i % 7));
      opt.step(static_cast<T>(0.5));
    }
    std::vector<T> out(w.value().data(), w.value().data() + 37 * 29);
    return out;
  };
  for (int decay_mode : {0, 1, 2}) {
    ASSERT_TRUE(simd::use(targets.front()).ok());
    const std::vector<float> f_best = run(0.0f, decay_mode);
    const std::vector<double> d_best = run(0.0, decay_mode);
    for (const std::string& t : targets) {
      ASSERT_TRUE(simd::use(t).ok()) << t;
      const std::vector<float> f = run(0.0f, decay_mode);
      const std::vector<double> d = run(0.0, decay_mode);
      EXPECT_EQ(std::memcmp(f.data(), f_best.data(), 4 * f.size()), 0)
          << t << " float, decay mode " << decay_mode;
      EXPECT_EQ(std::memcmp(d.data(), d_best.data(), 8 * d.size()), 0)
          << t << " double, decay mode " << decay_mode;
    }
  }
}

TEST(Rmsprop, PlainMomentumAndCenteredFollowTheRule) {
  for (int variant = 0; variant < 3; ++variant) {
    RmspropConfig cfg;
    cfg.lr = 0.01;
    cfg.alpha = 0.9;
    cfg.eps = 1e-6;
    cfg.weight_decay = 0.05;
    cfg.momentum = variant >= 1 ? 0.5 : 0.0;
    cfg.centered = variant == 2;
    ParamStore<double> s;
    Param<double> w = s.add("w", 1, 3);
    std::vector<Ref> ref = {{0.4}, {-1.1}, {2.0}};
    for (int i = 0; i < 3; ++i) w.value()(0, i) = ref[i].p;
    Rmsprop<double> opt(s, cfg);
    for (int t = 1; t <= 15; ++t) {
      for (int i = 0; i < 3; ++i) {
        double g = std::cos(0.3 * t * (i + 1));
        w.grad()(0, i) = g;
        Ref& r = ref[i];
        g += cfg.weight_decay * r.p;
        r.v = cfg.alpha * r.v + (1 - cfg.alpha) * g * g;
        double avg;
        if (cfg.centered) {
          r.ga = cfg.alpha * r.ga + (1 - cfg.alpha) * g;
          avg = std::sqrt(r.v - r.ga * r.ga) + cfg.eps;
        } else {
          avg = std::sqrt(r.v) + cfg.eps;
        }
        if (cfg.momentum > 0) {
          r.buf = cfg.momentum * r.buf + g / avg;
          r.p -= cfg.lr * r.buf;
        } else {
          r.p -= cfg.lr * g / avg;
        }
      }
      opt.step();
      for (int i = 0; i < 3; ++i)
        ASSERT_NEAR(w.value()(0, i), ref[i].p, 1e-9) << variant << " " << t;
    }
  }
  // First plain step by hand: v = 0.1 g^2, p -= lr g / (sqrt(0.1) |g| + eps).
  ParamStore<double> s;
  Param<double> w = s.add("w", 1, 1);
  w.value()(0, 0) = 1.0;
  w.grad()(0, 0) = 2.0;
  RmspropConfig cfg;
  cfg.lr = 0.01;
  cfg.alpha = 0.9;
  Rmsprop<double> opt(s, cfg);
  opt.step();
  EXPECT_NEAR(w.value()(0, 0), 1.0 - 0.01 * 2.0 / (std::sqrt(0.1) * 2.0 + 1e-8), 1e-12);
}

// The same for Rmsprop's loop: plain, centered, with momentum, and both.
TEST(Rmsprop, EverySimdTargetGivesTheSameBytes) {
  const std::vector<std::string> targets = simd::available();
  ASSERT_FALSE(targets.empty());
  struct BestTargetAfterwards {
    ~BestTargetAfterwards() { (void)simd::use("best"); }
  } restore;
  auto run = [](auto zero, bool centered, double momentum) {
    using T = decltype(zero);
    ParamStore<T> s;
    Param<T> w = s.add("w", 37, 29);
    for (int i = 0; i < 37 * 29; ++i) w.value().data()[i] = static_cast<T>(std::sin(0.37 * i));
    RmspropConfig cfg;
    cfg.lr = 1e-3;
    cfg.weight_decay = 0.01;
    cfg.centered = centered;
    cfg.momentum = momentum;
    Rmsprop<T> opt(s, cfg);
    for (int t = 0; t < 25; ++t) {
      for (int i = 0; i < 37 * 29; ++i)
        w.grad().data()[i] = static_cast<T>(std::cos(0.11 * i + t) * (1 + i % 7));
      opt.step(static_cast<T>(0.5));
    }
    return std::vector<T>(w.value().data(), w.value().data() + 37 * 29);
  };
  for (bool centered : {false, true}) {
    for (double momentum : {0.0, 0.9}) {
      ASSERT_TRUE(simd::use(targets.front()).ok());
      const std::vector<float> f_best = run(0.0f, centered, momentum);
      const std::vector<double> d_best = run(0.0, centered, momentum);
      for (const std::string& t : targets) {
        ASSERT_TRUE(simd::use(t).ok()) << t;
        const std::vector<float> f = run(0.0f, centered, momentum);
        const std::vector<double> d = run(0.0, centered, momentum);
        EXPECT_EQ(std::memcmp(f.data(), f_best.data(), 4 * f.size()), 0)
            << t << " float, centered " << centered << " momentum " << momentum;
        EXPECT_EQ(std::memcmp(d.data(), d_best.data(), 8 * d.size()), 0)
            << t << " double, centered " << centered << " momentum " << momentum;
      }
    }
  }
}

TEST(GradClip, ScalesToTheMaxNormOverSeveralStoresAndLeavesSmallGradients) {
  ParamStore<float> a, b;
  Param<float> pa = a.add("x", 1, 2), pb = b.add("y", 2, 1);
  pa.grad() << 3.0f, 0.0f;
  pb.grad() << 0.0f, 4.0f;
  std::vector<ParamStore<float>*> both = {&a, &b};
  EXPECT_NEAR(grad_norm<float>(both), 5.0, 1e-12);
  double before = clip_grad_norm<float>(both, 1.0);
  EXPECT_NEAR(before, 5.0, 1e-12);
  EXPECT_NEAR(grad_norm<float>(both), 1.0, 1e-6);
  EXPECT_NEAR(pa.grad()(0, 0), 0.6f, 1e-6);
  EXPECT_NEAR(pb.grad()(1, 0), 0.8f, 1e-6);
  const float kept = pa.grad()(0, 0);
  double n2 = clip_grad_norm(a, 10.0);
  EXPECT_NEAR(n2, 0.6, 1e-6);
  EXPECT_EQ(pa.grad()(0, 0), kept);  // unchanged below the limit
  EXPECT_NEAR(clip_coefficient(5.0, 1.0), 1.0 / (5.0 + 1e-6), 1e-15);
  EXPECT_EQ(clip_coefficient(0.5, 1.0), 1.0);
}

}  // namespace
}  // namespace mf::nn
