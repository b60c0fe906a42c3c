#include "operators/env/simple_spread.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include "base/counter_rng.h"
#include "base/portable_math.h"
#include "operators/env/pettingzoo_rng.h"
#include "operators/nn/simd.h"

namespace mf::env {
namespace {

SimpleSpread make(int agents, int envs, int max_cycles = 25, double lr = 0.5,
                  bool continuous = false) {
  SpreadConfig c;
  c.agents = agents;
  c.envs = envs;
  c.max_cycles = max_cycles;
  c.local_ratio = lr;
  c.continuous = continuous;
  EXPECT_EQ(SimpleSpread::validate(c), "");
  return SimpleSpread(c);
}

// A plain per-env implementation written straight from the spec (section 4 and 6), used to check
// the vectorised kernels (fixed-N and general) bit for bit.
struct RefWorld {
  int n;
  std::vector<double> p, v, l;  // interleaved xy
  std::vector<double> rew, loc;
  double g = 0.0;
  int pairs = 0;

  void step(const int32_t* act, double lr) {
    std::vector<double> f(2 * n);
    for (int i = 0; i < n; ++i) {
      double u[2] = {0.0, 0.0};
      if (act[i] == 1) u[0] = -1.0;
      if (act[i] == 2) u[0] = +1.0;
      if (act[i] == 3) u[1] = -1.0;
      if (act[i] == 4) u[1] = +1.0;
      f[2 * i] = u[0] * 5.0 + 0.0;
      f[2 * i + 1] = u[1] * 5.0 + 0.0;
    }
    physics(f, lr);
  }

  void step_continuous(const float* act, double lr) {
    std::vector<double> f(2 * n);
    for (int i = 0; i < n; ++i) {
      float c[5];
      for (int j = 0; j < 5; ++j) c[j] = std::clamp(act[5 * i + j], 0.0f, 1.0f);
      const float dx = c[2] - c[1], dy = c[4] - c[3];
      f[2 * i] = static_cast<double>(dx) * 5.0 + 0.0;
      f[2 * i + 1] = static_cast<double>(dy) * 5.0 + 0.0;
    }
    physics(f, lr);
  }

  void physics(std::vector<double>& f, double lr) {
    for (int a = 0; a < n; ++a) {
      for (int b = a + 1; b < n; ++b) {
        const double d[2] = {p[2 * a] - p[2 * b], p[2 * a + 1] - p[2 * b + 1]};
        const double dist = std::sqrt(d[0] * d[0] + d[1] * d[1]);
        const double x = -(dist - (0.15 + 0.15)) / 0.001;
        const double sp = std::max(x, 0.0) + pmath::log1p(pmath::exp(-std::abs(x)));
        const double pen = sp * 0.001;
        for (int c = 0; c < 2; ++c) {
          const double force = ((100.0 * d[c]) / dist) * pen;
          f[2 * a + c] = force + f[2 * a + c];
          f[2 * b + c] = (-force) + f[2 * b + c];
        }
      }
    }
    for (int i = 0; i < 2 * n; ++i) {
      p[i] = p[i] + v[i] * 0.1;
      v[i] = v[i] * (1 - 0.25);
      v[i] = v[i] + (f[i] / 1.0) * 0.1;
    }
    g = 0.0;
    for (int k = 0; k < n; ++k) {
      double m = 0.0;
      for (int j = 0; j < n; ++j) {
        const double dx = p[2 * j] - l[2 * k], dy = p[2 * j + 1] - l[2 * k + 1];
        const double d = std::sqrt(dx * dx + dy * dy);
        if (j == 0 || d < m) m = d;
      }
      g -= m;
    }
    rew.assign(n, 0.0);
    loc.assign(n, 0.0);
    pairs = 0;
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < n; ++j) {
        if (j == i) continue;
        const double dx = p[2 * j] - p[2 * i], dy = p[2 * j + 1] - p[2 * i + 1];
        if (std::sqrt(dx * dx + dy * dy) < 0.3) {
          loc[i] -= 1.0;
          if (j > i) ++pairs;
        }
      }
      rew[i] = g * (1 - lr) + loc[i] * lr;
    }
  }
};

// Random states with agents packed into a small square so that contacts are frequent.
void pack_agents(SimpleSpread& env, uint64_t seed, double half_width) {
  const int n = env.agents();
  const rng::StreamKey key = rng::StreamKey::make(seed, rng::stream_id("test.pack"), 0, 0);
  std::vector<double> p(2 * n), v(2 * n), l(2 * n);
  for (int e = 0; e < env.envs(); ++e) {
    for (int q = 0; q < 2 * n; ++q) {
      p[q] = half_width * (2.0 * key.uniform(e, q, 0) - 1.0);
      v[q] = 2.0 * key.uniform(e, q, 1) - 1.0;
      l[q] = 2.0 * key.uniform(e, q, 2) - 1.0;
    }
    env.set_state(e, p.data(), v.data(), l.data());
  }
}

std::vector<int32_t> random_actions(int n, int envs, uint64_t step) {
  const rng::StreamKey key = rng::StreamKey::make(3, rng::stream_id("test.actions"), 0, step);
  std::vector<int32_t> a(static_cast<size_t>(n) * envs);
  for (int e = 0; e < envs; ++e)
    for (int i = 0; i < n; ++i) a[e * n + i] = static_cast<int32_t>(key.below(5, e, i, 0));
  return a;
}

TEST(Validate, NamesTheBadField) {
  SpreadConfig c;
  EXPECT_EQ(SimpleSpread::validate(c), "");
  c.agents = 0;
  EXPECT_NE(SimpleSpread::validate(c).find("agents"), std::string::npos);
  c = {};
  c.envs = 0;
  EXPECT_NE(SimpleSpread::validate(c).find("envs"), std::string::npos);
  c = {};
  c.max_cycles = 0;
  EXPECT_NE(SimpleSpread::validate(c).find("max_cycles"), std::string::npos);
  c = {};
  c.local_ratio = 1.5;
  EXPECT_NE(SimpleSpread::validate(c).find("local_ratio"), std::string::npos);
  c.local_ratio = -0.1;
  EXPECT_NE(SimpleSpread::validate(c).find("local_ratio"), std::string::npos);
  c.local_ratio = std::nan("");
  EXPECT_NE(SimpleSpread::validate(c).find("local_ratio"), std::string::npos);
  c.local_ratio = 1.0;
  EXPECT_EQ(SimpleSpread::validate(c), "");
}

// The memory estimate (validation, before anything opens) is what the constructor allocates.
TEST(SimpleSpread, StateBytesAreWhatTheConstructorAllocates) {
  for (const auto& [agents, envs] : {std::pair{3, 1}, std::pair{3, 16}, std::pair{7, 5}}) {
    SpreadConfig c;
    c.agents = agents;
    c.envs = envs;
    SimpleSpread env(c);
    EXPECT_EQ(env.state_bytes(), SimpleSpread::state_bytes(c)) << agents << " " << envs;
  }
}

TEST(SimpleSpread, Dimensions) {
  for (int n : {1, 3, 7, 12}) {
    SimpleSpread env = make(n, 2);
    EXPECT_EQ(env.obs_dim(), 6 * n);
    EXPECT_EQ(env.state_dim(), 6 * n * n);
    EXPECT_EQ(env.agents(), n);
    EXPECT_EQ(env.envs(), 2);
  }
}

// The spec's formula with the portable exp and log1p (base/portable_math.h: the same bits on
// every CPU), exactly, shortcuts included; and glibc's value within 2 ulp.
TEST(SimpleSpread, ContactPenetrationMatchesSpecFormula) {
  auto spec = [](double v) {
    return 0.001 * (std::max(v, 0.0) + pmath::log1p(pmath::exp(-std::abs(v))));
  };
  auto glibc = [](double v) {
    return 0.001 * (std::max(v, 0.0) + std::log1p(std::exp(-std::abs(v))));
  };
  for (int i = 0; i < 100000; ++i) {
    const double v = -700.0 + 760.0 * (i / 100000.0);
    EXPECT_NEAR(contact_penetration(v), glibc(v), 4.5e-16 * glibc(v)) << v;
  }
  const rng::StreamKey key = rng::StreamKey::make(1, rng::stream_id("test.pen"), 0, 0);
  for (int i = 0; i < 400000; ++i) {
    const double v = -800.0 + 860.0 * key.uniform(i, 0, 0);
    ASSERT_EQ(contact_penetration(v), spec(v)) << v;
  }
  // Around the two shortcuts' thresholds.
  for (double c : {-746.0, -745.2, -745.1, -744.4, -739.0, -738.23, -708.4, -40.0, -37.0}) {
    for (int i = -2000; i <= 2000; ++i) {
      const double v = c + i * 1e-4;
      ASSERT_EQ(contact_penetration(v), spec(v)) << v;
    }
  }
  EXPECT_EQ(contact_penetration(-1000.0), 0.0);
  EXPECT_GT(contact_penetration(-700.0), 0.0);  // tiny, not yet zero
}

// Runs `body` once on every SIMD target this machine has, forced through the dispatch mask
// (the step and observe loops are compiled per target, step_kernels.cc); the best target is
// restored afterwards, also when an assertion ends the body early.
template <typename Fn>
void on_every_simd_target(Fn&& body) {
  const std::vector<std::string> targets = nn::simd::available();
  ASSERT_FALSE(targets.empty());
  struct BestTargetAfterwards {
    ~BestTargetAfterwards() { (void)nn::simd::use("best"); }
  } restore;
  for (const std::string& t : targets) {
    SCOPED_TRACE("SIMD target " + t);
    ASSERT_TRUE(nn::simd::use(t).ok()) << t;
    body();
    if (::testing::Test::HasFatalFailure()) return;
  }
}

TEST(SimpleSpread, KernelsMatchPlainReferenceBitForBit) {
  on_every_simd_target([] {
    // N <= 8 use the unrolled kernels, larger N the general one; E = 70 spans partial chunks.
    for (int n : {1, 2, 3, 5, 7, 8, 9, 12}) {
      const int envs = 70;
      SimpleSpread env = make(n, envs);
      env.reset(1, 0);
      pack_agents(env, 100 + n, 0.12 * std::sqrt(static_cast<double>(n)));
      std::vector<RefWorld> ref(envs);
      for (int e = 0; e < envs; ++e) {
        ref[e].n = n;
        ref[e].p.resize(2 * n);
        ref[e].v.resize(2 * n);
        ref[e].l.resize(2 * n);
        env.get_state(e, ref[e].p.data(), ref[e].v.data(), ref[e].l.data());
      }
      int contacts = 0;
      for (int t = 0; t < 20; ++t) {
        const std::vector<int32_t> a = random_actions(n, envs, t);
        env.step(a.data());
        std::vector<double> p(2 * n), v(2 * n);
        for (int e = 0; e < envs; ++e) {
          ref[e].step(a.data() + e * n, 0.5);
          env.get_state(e, p.data(), v.data(), nullptr);
          ASSERT_EQ(p, ref[e].p) << "n=" << n << " e=" << e << " t=" << t;
          ASSERT_EQ(v, ref[e].v) << "n=" << n << " e=" << e << " t=" << t;
          ASSERT_EQ(env.global_reward()[e], ref[e].g);
          ASSERT_EQ(env.colliding_pairs()[e], ref[e].pairs);
          contacts += ref[e].pairs;
          for (int i = 0; i < n; ++i) {
            ASSERT_EQ(env.rewards()[e * n + i], ref[e].rew[i]);
            ASSERT_EQ(env.local_reward()[e * n + i], ref[e].loc[i]);
          }
        }
      }
      if (n >= 2) {
        EXPECT_GT(contacts, 0) << "n=" << n << ": the test should exercise contacts";
      }
    }
  });
}

// Bench-like states (uniform reset, random actions, whole episodes): most contact forces are
// negligible here, which exercises the exact skipping of absorbed forces.
TEST(SimpleSpread, KernelsMatchPlainReferenceOverUniformEpisodes) {
  on_every_simd_target([] {
    for (int n : {2, 3, 5, 9}) {
      for (bool continuous : {false, true}) {
        const int envs = 300;
        SimpleSpread env = make(n, envs, 25, 0.5, continuous);
        std::vector<RefWorld> ref(envs);
        const rng::StreamKey ck = rng::StreamKey::make(4, rng::stream_id("test.cont"), n, 0);
        std::vector<float> cact(static_cast<size_t>(envs) * n * 5);
        for (int ep = 0; ep < 3; ++ep) {
          env.reset(21, ep);
          for (int e = 0; e < envs; ++e) {
            ref[e].n = n;
            ref[e].p.resize(2 * n);
            ref[e].v.resize(2 * n);
            ref[e].l.resize(2 * n);
            env.get_state(e, ref[e].p.data(), ref[e].v.data(), ref[e].l.data());
          }
          for (int t = 0; t < 25; ++t) {
            const std::vector<int32_t> a = random_actions(n, envs, 1000 * ep + t);
            if (continuous) {
              // Mostly in [0, 1], some outside (clipped), some exact zeros differences.
              for (size_t q = 0; q < cact.size(); ++q) {
                const float r = ck.uniform_f(ep * 100 + t, q, 0);
                cact[q] = r < 0.1f ? 0.5f : 1.4f * r - 0.2f;
              }
              env.step_continuous(cact.data());
            } else {
              env.step(a.data());
            }
            std::vector<double> p(2 * n), v(2 * n);
            for (int e = 0; e < envs; ++e) {
              if (continuous) {
                ref[e].step_continuous(cact.data() + static_cast<size_t>(e) * n * 5, 0.5);
              } else {
                ref[e].step(a.data() + e * n, 0.5);
              }
              env.get_state(e, p.data(), v.data(), nullptr);
              ASSERT_EQ(p, ref[e].p) << "n=" << n << " e=" << e << " t=" << t;
              ASSERT_EQ(v, ref[e].v) << "n=" << n << " e=" << e << " t=" << t;
              ASSERT_EQ(env.global_reward()[e], ref[e].g);
              ASSERT_EQ(env.colliding_pairs()[e], ref[e].pairs);
            }
          }
        }
      }
    }
  });
}

// Every output of the step and both observation kinds have the same bytes on every SIMD target,
// over whole episodes at several N (unrolled and general kernels, partial chunks).
TEST(SimpleSpread, EverySimdTargetStepsAndObservesTheSameBytes) {
  struct Run {
    std::vector<double> state, rewards, obs64;
    std::vector<float> obs;
    std::vector<int32_t> pairs;
  };
  auto run = [](int n) {
    const int envs = 45;
    SimpleSpread env = make(n, envs, 25, 0.3);
    Run r;
    std::vector<double> p(2 * n), v(2 * n), l(2 * n);
    std::vector<float> obs(static_cast<size_t>(envs) * n * 6 * n);
    std::vector<double> obs64(obs.size());
    for (int ep = 0; ep < 2; ++ep) {
      env.reset(9, ep);
      for (int t = 0; t < 25; ++t) {
        const std::vector<int32_t> a = random_actions(n, envs, 100 * ep + t);
        env.step(a.data());
        env.observe_rows(0, envs, obs.data());
        env.observe_f64_rows(0, envs, obs64.data());
        r.obs.insert(r.obs.end(), obs.begin(), obs.end());
        r.obs64.insert(r.obs64.end(), obs64.begin(), obs64.end());
        r.rewards.insert(r.rewards.end(), env.rewards(), env.rewards() + envs * n);
        r.rewards.insert(r.rewards.end(), env.landmark_nearest_distance(),
                         env.landmark_nearest_distance() + envs * n);
        r.rewards.insert(r.rewards.end(), env.global_reward(), env.global_reward() + envs);
        r.pairs.insert(r.pairs.end(), env.colliding_pairs(), env.colliding_pairs() + envs);
        for (int e = 0; e < envs; ++e) {
          env.get_state(e, p.data(), v.data(), l.data());
          r.state.insert(r.state.end(), p.begin(), p.end());
          r.state.insert(r.state.end(), v.begin(), v.end());
        }
      }
    }
    return r;
  };
  for (int n : {1, 3, 6, 10}) {
    const Run best = run(n);
    on_every_simd_target([&] {
      const Run got = run(n);
      ASSERT_EQ(std::memcmp(got.state.data(), best.state.data(), 8 * best.state.size()), 0)
          << "n=" << n;
      ASSERT_EQ(std::memcmp(got.rewards.data(), best.rewards.data(), 8 * best.rewards.size()), 0)
          << "n=" << n;
      ASSERT_EQ(std::memcmp(got.obs.data(), best.obs.data(), 4 * best.obs.size()), 0) << "n=" << n;
      ASSERT_EQ(std::memcmp(got.obs64.data(), best.obs64.data(), 8 * best.obs64.size()), 0)
          << "n=" << n;
      ASSERT_EQ(got.pairs, best.pairs) << "n=" << n;
    });
  }
}

TEST(SimpleSpread, CollisionThresholdIsExactAtTheBoundary) {
  // Two agents whose distance straddles 0.3 by a few ulps: the kernel's test (squared distance
  // against a precomputed bound) must agree with sqrt(dx*dx + dy*dy) < 0.3 every time.
  SimpleSpread env = make(2, 1);
  const double v[4] = {0, 0, 0, 0}, l[4] = {1, 1, -1, -1};
  const int32_t a[2] = {0, 0};
  int hits = 0, misses = 0;
  for (double y0 : {0.0, 0.1, 0.17}) {
    const double dy = y0;
    const double dx0 = std::sqrt(0.3 * 0.3 - dy * dy);
    double dx = dx0;
    for (int k = 0; k < 40; ++k) dx = std::nextafter(dx, 0.0);
    for (int k = 0; k < 80; ++k, dx = std::nextafter(dx, 1.0)) {
      // Positions after the step equal these (velocities are zero).
      const double p[4] = {0.25, 0.5, 0.25 + dx, 0.5 + dy};
      env.set_state(0, p, v, l);
      env.step(a);
      const double ddx = env.agent_x()[1] - env.agent_x()[0];
      const double ddy = env.agent_y()[1] - env.agent_y()[0];
      const bool want = std::sqrt(ddx * ddx + ddy * ddy) < 0.3;
      ASSERT_EQ(env.colliding_pairs()[0], want ? 1 : 0) << dx << " " << dy;
      (want ? hits : misses) += 1;
    }
  }
  EXPECT_GT(hits, 0);
  EXPECT_GT(misses, 0);
}

TEST(SimpleSpread, ObservationLayoutFollowsSpecSegments) {
  for (int n : {1, 3, 7}) {
    SimpleSpread env = make(n, 3);
    env.reset(5, 1);
    const int e = 2, od = 6 * n;
    std::vector<double> p(2 * n), v(2 * n), l(2 * n);
    for (int q = 0; q < 2 * n; ++q) {
      p[q] = 0.1 * q - 0.3;
      v[q] = 0.01 * q + 0.5;
      l[q] = -0.07 * q + 0.2;
    }
    env.set_state(e, p.data(), v.data(), l.data());
    std::vector<float> obs(3 * n * od, -99.0f);
    std::vector<double> obs64(3 * n * od, -99.0);
    env.observe_rows(e, e + 1, obs.data());
    env.observe_f64_rows(e, e + 1, obs64.data());
    EXPECT_EQ(obs[0], -99.0f);  // rows outside [e, e+1) untouched
    for (int i = 0; i < n; ++i) {
      const double* r = obs64.data() + (e * n + i) * od;
      const float* rf = obs.data() + (e * n + i) * od;
      EXPECT_EQ(r[0], v[2 * i]);
      EXPECT_EQ(r[1], v[2 * i + 1]);
      EXPECT_EQ(r[2], p[2 * i]);
      EXPECT_EQ(r[3], p[2 * i + 1]);
      for (int k = 0; k < n; ++k) {
        EXPECT_EQ(r[4 + 2 * k], l[2 * k] - p[2 * i]);
        EXPECT_EQ(r[5 + 2 * k], l[2 * k + 1] - p[2 * i + 1]);
      }
      int s = 4 + 2 * n;
      for (int j = 0; j < n; ++j) {
        if (j == i) continue;
        EXPECT_EQ(r[s], p[2 * j] - p[2 * i]);
        EXPECT_EQ(r[s + 1], p[2 * j + 1] - p[2 * i + 1]);
        s += 2;
      }
      EXPECT_EQ(s, 4 * n + 2);
      for (; s < od; ++s) EXPECT_EQ(r[s], 0.0);  // communication: always zero
      for (int q = 0; q < od; ++q) EXPECT_EQ(rf[q], static_cast<float>(r[q]));
    }
    // state() is every agent's observation concatenated.
    std::vector<float> st(3 * env.state_dim(), -1.0f);
    env.state_rows(e, e + 1, st.data());
    for (int q = 0; q < env.state_dim(); ++q)
      EXPECT_EQ(st[e * env.state_dim() + q], obs[e * n * od + q]);
    // Positions and landmarks outputs, interleaved xy.
    std::vector<float> pos(3 * n * 2), lm(3 * n * 2);
    env.positions_rows(e, e + 1, pos.data());
    env.landmarks_rows(e, e + 1, lm.data());
    for (int q = 0; q < 2 * n; ++q) {
      EXPECT_EQ(pos[e * 2 * n + q], static_cast<float>(p[q]));
      EXPECT_EQ(lm[e * 2 * n + q], static_cast<float>(l[q]));
    }
  }
}

TEST(SimpleSpread, FirstStepAfterResetDoesNotMovePositions) {
  SimpleSpread env = make(4, 50);
  env.reset(11, 3);
  std::vector<double> x0(env.agent_x(), env.agent_x() + 200),
      y0(env.agent_y(), env.agent_y() + 200);
  const std::vector<int32_t> a = random_actions(4, 50, 0);
  env.step(a.data());
  for (int q = 0; q < 200; ++q) {
    EXPECT_EQ(env.agent_x()[q], x0[q]);
    EXPECT_EQ(env.agent_y()[q], y0[q]);
  }
  // Velocities did change (someone pushed).
  double speed = 0.0;
  for (int q = 0; q < 200; ++q) speed += std::abs(env.agent_vx()[q]) + std::abs(env.agent_vy()[q]);
  EXPECT_GT(speed, 1.0);
}

TEST(SimpleSpread, TruncatesAtMaxCyclesAndRefusesFurtherSteps) {
  SimpleSpread env = make(3, 4, 7);
  EXPECT_NE(env.check_can_step(0, 4).find("has not been reset"), std::string::npos);
  env.reset(2, 0);
  const std::vector<int32_t> a(12, 2);
  for (int t = 1; t <= 7; ++t) {
    ASSERT_EQ(env.check_can_step(0, 4), "") << t;
    env.step(a.data());
    EXPECT_EQ(env.step_count()[3], t);
    EXPECT_EQ(env.truncated()[3], t == 7 ? 1 : 0);
    EXPECT_NE(env.rewards()[0], 0.0);  // the truncating step still has rewards
  }
  const std::string m = env.check_can_step(0, 4);
  EXPECT_NE(m.find("env 0 episode is truncated"), std::string::npos) << m;
  EXPECT_NE(m.find("reset"), std::string::npos) << m;
  env.reset_rows(0, 2, 2, 1);
  EXPECT_EQ(env.check_can_step(0, 2), "");
  EXPECT_NE(env.check_can_step(0, 4).find("env 2"), std::string::npos);
  EXPECT_EQ(env.truncated()[0], 0);
  EXPECT_EQ(env.step_count()[0], 0);
  EXPECT_NE(env.check_can_step(3, 5).find("outside"), std::string::npos);
}

TEST(SimpleSpread, RewardFormulaIdentity) {
  SimpleSpread env = make(5, 64, 25, 0.3);
  env.reset(4, 0);
  pack_agents(env, 7, 0.4);
  int overlapping = 0;
  for (int t = 0; t < 10; ++t) {
    const std::vector<int32_t> a = random_actions(5, 64, t);
    env.step(a.data());
    for (int e = 0; e < 64; ++e) {
      double sum_c = 0.0, g = 0.0;
      for (int k = 0; k < 5; ++k) {
        // D_k is the distance from landmark k to its nearest agent.
        double m = 1e300;
        for (int j = 0; j < 5; ++j) {
          const double dx = env.agent_x()[e * 5 + j] - env.landmark_x()[e * 5 + k];
          const double dy = env.agent_y()[e * 5 + j] - env.landmark_y()[e * 5 + k];
          m = std::min(m, std::sqrt(dx * dx + dy * dy));
        }
        EXPECT_EQ(env.landmark_nearest_distance()[e * 5 + k], m);
        g = g - m;
      }
      EXPECT_EQ(env.global_reward()[e], g);
      for (int i = 0; i < 5; ++i) {
        const double c = env.local_reward()[e * 5 + i];
        sum_c += c;
        EXPECT_EQ(env.rewards()[e * 5 + i], g * (1 - 0.3) + c * 0.3);
        EXPECT_EQ(env.reward_at(e, i, 0.3), env.rewards()[e * 5 + i]);
      }
      EXPECT_EQ(sum_c, -2.0 * env.colliding_pairs()[e]);
      overlapping += env.colliding_pairs()[e];
    }
  }
  EXPECT_GT(overlapping, 0);
}

TEST(SimpleSpread, LocalRatioZeroAndOne) {
  for (double lr : {0.0, 1.0}) {
    SimpleSpread env = make(3, 32, 25, lr);
    env.reset(9, 0);
    pack_agents(env, 3, 0.3);
    const std::vector<int32_t> a = random_actions(3, 32, 0);
    env.step(a.data());
    for (int e = 0; e < 32; ++e) {
      for (int i = 0; i < 3; ++i) {
        EXPECT_EQ(env.rewards()[e * 3 + i],
                  lr == 0.0 ? env.global_reward()[e] : env.local_reward()[e * 3 + i]);
      }
    }
  }
  // The curriculum changes local_ratio between steps; the next step uses the new value.
  SimpleSpread env = make(3, 8, 25, 0.5);
  env.reset(9, 0);
  env.set_local_ratio(0.0);
  const std::vector<int32_t> a = random_actions(3, 8, 0);
  env.step(a.data());
  EXPECT_EQ(env.local_ratio(), 0.0);
  for (int e = 0; e < 8; ++e) EXPECT_EQ(env.rewards()[e * 3], env.global_reward()[e]);
  EXPECT_NE(SimpleSpread::check_local_ratio(2.0), "");
}

TEST(SimpleSpread, ContactForcesAreSymmetric) {
  // Two agents at rest, no action: after one step v = F * 0.1 and F_0 = -F_1 exactly.
  SimpleSpread env = make(2, 1);
  const double p[4] = {0.1, 0.2, 0.25, 0.13}, v[4] = {0, 0, 0, 0}, l[4] = {0.5, 0.5, -0.5, -0.5};
  env.set_state(0, p, v, l);
  const int32_t a[2] = {0, 0};
  env.step(a);
  EXPECT_GT(std::abs(env.agent_vx()[0]), 0.01);
  EXPECT_EQ(env.agent_vx()[0], -env.agent_vx()[1]);
  EXPECT_EQ(env.agent_vy()[0], -env.agent_vy()[1]);
  EXPECT_LT(env.agent_vx()[0], 0.0);  // pushed away from the agent on its right
  // Many agents: total momentum of contact forces stays (numerically) zero.
  SimpleSpread big = make(7, 40);
  big.reset(1, 0);
  pack_agents(big, 5, 0.35);
  std::vector<double> pp(14), vv(14), ll(14);
  for (int e = 0; e < 40; ++e) {
    big.get_state(e, pp.data(), vv.data(), ll.data());
    std::fill(vv.begin(), vv.end(), 0.0);
    big.set_state(e, pp.data(), vv.data(), ll.data());
  }
  const std::vector<int32_t> zero(7 * 40, 0);
  big.step(zero.data());
  double max_speed = 0.0;
  for (int e = 0; e < 40; ++e) {
    double sx = 0.0, sy = 0.0;
    for (int i = 0; i < 7; ++i) {
      sx += big.agent_vx()[e * 7 + i];
      sy += big.agent_vy()[e * 7 + i];
      max_speed = std::max(max_speed, std::abs(big.agent_vx()[e * 7 + i]));
    }
    EXPECT_NEAR(sx, 0.0, 1e-13);
    EXPECT_NEAR(sy, 0.0, 1e-13);
  }
  EXPECT_GT(max_speed, 0.1);
}

TEST(SimpleSpread, NoNanOverLongRandomRuns) {
  for (int n : {3, 6, 10}) {
    SimpleSpread env = make(n, 96, 25);
    std::vector<float> obs(96 * n * 6 * n);
    for (int ep = 0; ep < 12; ++ep) {
      env.reset(17, ep);
      for (int t = 0; t < 25; ++t) {
        const std::vector<int32_t> a = random_actions(n, 96, ep * 100 + t);
        ASSERT_EQ(env.check_can_step(0, 96), "");
        env.step(a.data());
        env.observe_rows(0, 96, obs.data());
        for (float x : obs) ASSERT_TRUE(std::isfinite(x)) << "n=" << n;
        for (int q = 0; q < 96 * n; ++q) ASSERT_TRUE(std::isfinite(env.rewards()[q]));
      }
    }
  }
  // Continuous actions, including values outside [0, 1] (clipped).
  SimpleSpread env = make(4, 50, 25, 0.5, true);
  env.reset(3, 0);
  std::vector<float> act(50 * 4 * 5);
  const rng::StreamKey key = rng::StreamKey::make(2, rng::stream_id("test.cont"), 0, 0);
  for (int t = 0; t < 25; ++t) {
    for (size_t q = 0; q < act.size(); ++q) act[q] = 3.0f * key.uniform_f(t, q, 0) - 1.0f;
    ASSERT_EQ(env.check_continuous_actions(act.data(), 0, 50), "");
    env.step_continuous(act.data());
    for (int q = 0; q < 200; ++q) ASSERT_TRUE(std::isfinite(env.agent_vx()[q]));
  }
}

TEST(SimpleSpread, ContinuousActionsUseFloat32DifferenceAndClipping) {
  SimpleSpread env = make(1, 1, 25, 0.5, true);
  const double p[2] = {0, 0}, v[2] = {0, 0}, l[2] = {0.5, 0.5};
  env.set_state(0, p, v, l);
  // a2 - a1 = 1 - 2^-30 is exact in double but rounds to 1.0f in float32.
  const float a[5] = {0.7f, 0x1.0p-30f, 1.0f, 2.0f /* clipped to 1 */, -3.0f /* clipped to 0 */};
  env.step_continuous(a);
  EXPECT_EQ(env.agent_vx()[0], 5.0 * 1.0 * 0.1);
  EXPECT_EQ(env.agent_vy()[0], (5.0 * -1.0) * 0.1);
}

TEST(SimpleSpread, CheckActionsNamesEnvAndAgent) {
  SimpleSpread env = make(3, 4);
  std::vector<int32_t> a(12, 4);
  EXPECT_EQ(env.check_actions(a.data(), 0, 4), "");
  a[2 * 3 + 1] = 5;
  EXPECT_EQ(env.check_actions(a.data(), 0, 4),
            "action of env 2 agent 1 is 5, outside the discrete range 0..4");
  EXPECT_EQ(env.check_actions(a.data(), 0, 2), "");  // only the checked rows matter
  a[3 * 3 + 0] = -1;
  EXPECT_EQ(env.check_actions(a.data(), 3, 4),
            "action of env 3 agent 0 is -1, outside the discrete range 0..4");
  std::vector<float> c(12 * 5, 0.5f);
  EXPECT_EQ(env.check_continuous_actions(c.data(), 0, 4), "");
  c[(1 * 3 + 2) * 5 + 3] = std::nanf("");
  const std::string m = env.check_continuous_actions(c.data(), 0, 4);
  EXPECT_EQ(m.rfind("continuous action of env 1 agent 2 component 3 is nan", 0), 0u) << m;
  c[(1 * 3 + 2) * 5 + 3] = INFINITY;
  EXPECT_NE(env.check_continuous_actions(c.data(), 0, 4).find("inf"), std::string::npos);
}

TEST(Reset, DistributionIsUniformOnTheSquare) {
  SimpleSpread env = make(3, 4000);
  env.reset(123, 0);
  const int m = 4000 * 3;
  for (const double* a : {env.agent_x(), env.agent_y(), env.landmark_x(), env.landmark_y()}) {
    double sum = 0.0, sq = 0.0, lo = 1.0, hi = -1.0;
    for (int q = 0; q < m; ++q) {
      sum += a[q];
      sq += a[q] * a[q];
      lo = std::min(lo, a[q]);
      hi = std::max(hi, a[q]);
    }
    EXPECT_NEAR(sum / m, 0.0, 0.03);       // sd of the mean: 0.0053
    EXPECT_NEAR(sq / m, 1.0 / 3.0, 0.02);  // variance of U(-1, 1)
    EXPECT_GE(lo, -1.0);
    EXPECT_LT(hi, 1.0);
    EXPECT_LT(lo, -0.99);
    EXPECT_GT(hi, 0.99);
  }
  for (int q = 0; q < m; ++q) {
    ASSERT_EQ(env.agent_vx()[q], 0.0);
    ASSERT_EQ(env.agent_vy()[q], 0.0);
  }
}

TEST(Reset, DeterministicPerSeedAndEpisode) {
  SimpleSpread a = make(3, 16), b = make(3, 16);
  a.reset(5, 2);
  b.reset(5, 2);
  EXPECT_EQ(a.save_state().agent_pos, b.save_state().agent_pos);
  EXPECT_EQ(a.save_state().landmark_pos, b.save_state().landmark_pos);
  b.reset(5, 3);
  EXPECT_NE(a.save_state().agent_pos, b.save_state().agent_pos);
  b.reset(6, 2);
  EXPECT_NE(a.save_state().agent_pos, b.save_state().agent_pos);
  // Counter-based: the value of an env depends on its index only, never on neighbours.
  EXPECT_NE(a.agent_x()[0], a.agent_x()[3]);
}

TEST(Reset, RowsSubrangeEqualsFullReset) {
  SimpleSpread full = make(4, 100), part = make(4, 100);
  full.reset(8, 4);
  part.reset(1, 1);
  part.reset_rows(37, 81, 8, 4);
  for (int q = 0; q < 400; ++q) {
    const bool in = q >= 37 * 4 && q < 81 * 4;
    EXPECT_EQ(part.agent_x()[q] == full.agent_x()[q], in) << q;
    EXPECT_EQ(part.landmark_y()[q] == full.landmark_y()[q], in) << q;
  }
}

TEST(Reset, PettingZooGeneratorTestVectors) {
  const std::array<uint64_t, 4> w = seed_sequence_words(0);
  EXPECT_EQ(w[0], 0xdb2cd7e7b0f478beULL);
  EXPECT_EQ(w[1], 0xabf4641a2c71ba49ULL);
  EXPECT_EQ(w[2], 0x20c6ed6d9d7b8d41ULL);
  EXPECT_EQ(w[3], 0x2c4099de223c39d4ULL);
  Pcg64 g(0);
  EXPECT_EQ(g.state_hi(), 0x1aa1b5345996452dULL);
  EXPECT_EQ(g.state_lo(), 0x09585eb7a69561e3ULL);
  EXPECT_EQ(g.inc_hi(), 0x418ddadb3af71a82ULL);
  EXPECT_EQ(g.inc_lo(), 0x588133bc447873a9ULL);
  EXPECT_EQ(g.next(), 0xa30febcfd9c2825fULL);
  EXPECT_EQ(g.next(), 0x4510bdf882d9d721ULL);
  EXPECT_EQ(g.next(), 0x0a7d3da94ecde8b8ULL);
  Pcg64 u(0);
  EXPECT_EQ(u.uniform(), 0.6369616873214543);
  EXPECT_EQ(u.uniform(), 0.2697867137638703);
  EXPECT_EQ(u.uniform(), 0.04097352393619469);
  Pcg64 h(42);
  EXPECT_EQ(h.next(), 0xc621fbcd16d92688ULL);
  EXPECT_EQ(h.next(), 0x705a5661a791ffc1ULL);
  EXPECT_EQ(h.next(), 0xdbcd12c26eda1624ULL);
  Pcg64 d(42);
  EXPECT_EQ(d.uniform_pm1(), 0.5479120971119267);
  EXPECT_EQ(d.uniform_pm1(), -0.12224312049589536);
  EXPECT_EQ(d.uniform_pm1(), 0.7171958398227649);
  EXPECT_EQ(d.uniform_pm1(), 0.3947360581187278);

  SimpleSpread env = make(3, 2);
  env.reset_pettingzoo(1, 0);
  double p[6], v[6], l[6];
  env.get_state(1, p, v, l);
  const double want_p[6] = {0.2739233746429086,  -0.4604265724722594, -0.9180529521276106,
                            -0.9669447289429418, 0.6265404784005448,  0.8255111545554434};
  const double want_l[6] = {0.21327155153435973, 0.4589931219679968, 0.08724998293084574,
                            0.8701448475755365,  0.6317071082430643, -0.9945229996597038};
  for (int q = 0; q < 6; ++q) {
    EXPECT_EQ(p[q], want_p[q]) << q;
    EXPECT_EQ(l[q], want_l[q]) << q;
    EXPECT_EQ(v[q], 0.0);
  }
}

TEST(SimpleSpread, StepRowsShardsEqualOneFullStep) {
  for (int n : {3, 9}) {
    SimpleSpread a = make(n, 77), b = make(n, 77);
    a.reset(3, 0);
    b.reset(3, 0);
    for (int t = 0; t < 6; ++t) {
      const std::vector<int32_t> act = random_actions(n, 77, t);
      a.step(act.data());
      b.step_rows(40, 77, act.data());  // any order, any split
      b.step_rows(0, 13, act.data());
      b.step_rows(13, 40, act.data());
    }
    const SpreadState sa = a.save_state(), sb = b.save_state();
    EXPECT_EQ(sa.agent_pos, sb.agent_pos);
    EXPECT_EQ(sa.agent_vel, sb.agent_vel);
    EXPECT_EQ(std::memcmp(a.rewards(), b.rewards(), 77 * n * sizeof(double)), 0);
  }
}

TEST(SimpleSpread, SaveLoadStateResumesIdentically) {
  SimpleSpread a = make(3, 10, 25, 0.25);
  a.reset(1, 0);
  for (int t = 0; t < 5; ++t) {
    const std::vector<int32_t> act = random_actions(3, 10, t);
    a.step(act.data());
  }
  const SpreadState saved = a.save_state();
  SimpleSpread b = make(3, 10, 25, 0.5);
  ASSERT_EQ(b.load_state(saved), "");
  EXPECT_EQ(b.local_ratio(), 0.25);
  EXPECT_EQ(b.step_count()[4], 5);
  for (int t = 5; t < 25; ++t) {
    const std::vector<int32_t> act = random_actions(3, 10, t);
    a.step(act.data());
    b.step(act.data());
  }
  EXPECT_EQ(a.save_state().agent_pos, b.save_state().agent_pos);
  EXPECT_EQ(std::memcmp(a.rewards(), b.rewards(), 30 * sizeof(double)), 0);
  EXPECT_EQ(b.truncated()[0], 1);
  SimpleSpread wrong = make(4, 10);
  EXPECT_NE(wrong.load_state(saved).find("agents=3"), std::string::npos);
}

}  // namespace
}  // namespace mf::env
