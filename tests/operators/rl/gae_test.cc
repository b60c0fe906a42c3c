#include "operators/rl/gae.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include "base/counter_rng.h"

namespace mf::rl {
namespace {

// A [T, R] problem with flags per group of k rows, filled from a counter-based stream.
struct Problem {
  int T, R, k;
  std::vector<float> rewards, values, trunc_values, last_values;
  std::vector<uint8_t> terminated, truncated;

  Problem(int steps, int rows, int rows_per_flag)
      : T(steps),
        R(rows),
        k(rows_per_flag),
        rewards(steps * rows),
        values(steps * rows),
        trunc_values(steps * rows),
        last_values(rows),
        terminated(steps * rows / rows_per_flag),
        truncated(steps * rows / rows_per_flag) {}

  void randomise(uint64_t seed, double p_term, double p_trunc) {
    const auto key = rng::StreamKey::make(seed, rng::stream_id("test.gae"), 0, 0);
    for (int i = 0; i < T * R; ++i) {
      rewards[i] = static_cast<float>(key.uniform(0, i, 0) * 2.0 - 1.0);
      values[i] = static_cast<float>(key.uniform(1, i, 0) * 4.0 - 2.0);
      trunc_values[i] = static_cast<float>(key.uniform(2, i, 0) * 4.0 - 2.0);
    }
    for (int r = 0; r < R; ++r) last_values[r] = static_cast<float>(key.uniform(3, r, 0) - 0.5);
    for (size_t f = 0; f < terminated.size(); ++f) {
      const double u = key.uniform(4, f, 0);
      terminated[f] = u < p_term ? 1 : 0;
      truncated[f] = (u >= p_term && u < p_term + p_trunc) ? 1 : 0;
      if (key.uniform(5, f, 0) < 0.05) terminated[f] = truncated[f] = 1;  // both set
    }
  }

  GaeInput input() const {
    GaeInput in;
    in.steps = T;
    in.rows = R;
    in.rows_per_flag = k;
    in.rewards = rewards.data();
    in.values = values.data();
    in.truncation_values = trunc_values.data();
    in.last_values = last_values.data();
    in.terminated = terminated.data();
    in.truncated = truncated.data();
    return in;
  }

  bool term(int t, int r) const { return terminated[(t * R + r) / k] != 0; }
  bool trunc(int t, int r) const { return truncated[(t * R + r) / k] != 0; }
  // Value after step t in double, or 0 at a termination.
  double next_value(int t, int r) const {
    if (term(t, r)) return 0.0;
    if (trunc(t, r)) return trunc_values[t * R + r];
    if (t == T - 1) return last_values[r];
    return values[(t + 1) * R + r];
  }
  bool ends(int t, int r) const { return term(t, r) || trunc(t, r) || t == T - 1; }
};

// Forward-sum reference in double: A_t = sum_l (gamma*lambda)^l delta_{t+l} up to the episode's
// (or buffer's) end. Structurally different from the backward recursion under test.
std::vector<double> reference_gae(const Problem& p, double gamma, double lambda) {
  std::vector<double> adv(p.T * p.R, 0.0);
  for (int r = 0; r < p.R; ++r) {
    for (int t = 0; t < p.T; ++t) {
      double sum = 0.0, w = 1.0;
      for (int u = t; u < p.T; ++u) {
        const double delta = p.rewards[u * p.R + r] + gamma * p.next_value(u, r) -
                             static_cast<double>(p.values[u * p.R + r]);
        sum += w * delta;
        if (p.ends(u, r)) break;
        w *= gamma * lambda;
      }
      adv[t * p.R + r] = sum;
    }
  }
  return adv;
}

// Monte Carlo reference in double: sum_l gamma^l r_{t+l} + gamma^(L) * bootstrap at the end.
std::vector<double> reference_returns(const Problem& p, double gamma) {
  std::vector<double> ret(p.T * p.R, 0.0);
  for (int r = 0; r < p.R; ++r) {
    for (int t = 0; t < p.T; ++t) {
      double sum = 0.0, w = 1.0;
      for (int u = t; u < p.T; ++u) {
        sum += w * p.rewards[u * p.R + r];
        w *= gamma;
        if (p.ends(u, r)) {
          sum += w * p.next_value(u, r);
          break;
        }
      }
      ret[t * p.R + r] = sum;
    }
  }
  return ret;
}

TEST(Gae, MatchesForwardSumReferenceWithMixedEpisodeEnds) {
  for (uint64_t seed = 1; seed <= 5; ++seed) {
    Problem p(17, 4 * 3, 3);
    p.randomise(seed, 0.08, 0.12);
    std::vector<float> adv(p.T * p.R), ret(p.T * p.R);
    compute_gae(p.input(), 0.97f, 0.9f, adv.data(), ret.data());
    const auto ref = reference_gae(p, 0.97, 0.9);
    for (int i = 0; i < p.T * p.R; ++i) {
      EXPECT_NEAR(adv[i], ref[i], 1e-4) << "seed " << seed << " index " << i;
      EXPECT_NEAR(ret[i], ref[i] + p.values[i], 1e-4) << "seed " << seed << " index " << i;
    }
  }
}

TEST(Gae, PerRowFlagsMatchReference) {
  Problem p(9, 5, 1);
  p.randomise(11, 0.1, 0.15);
  std::vector<float> adv(p.T * p.R);
  compute_gae(p.input(), 0.99f, 0.95f, adv.data(), nullptr);
  const auto ref = reference_gae(p, 0.99, 0.95);
  for (int i = 0; i < p.T * p.R; ++i) EXPECT_NEAR(adv[i], ref[i], 1e-4) << i;
}

// One env, one agent, 4 steps; the episode is truncated after step 1 and the env resets.
TEST(Gae, TruncationBootstrapsFromPostStepValueNotNextEpisode) {
  Problem p(4, 1, 1);
  p.rewards = {1.0f, 2.0f, 3.0f, 4.0f};
  p.values = {0.5f, 0.25f, -1.0f, 2.0f};
  p.trunc_values = {100.0f, 10.0f, 100.0f, 100.0f};  // only index 1 may be read
  p.last_values = {-3.0f};
  p.terminated = {0, 0, 0, 0};
  p.truncated = {0, 1, 0, 0};
  const float g = 0.5f, l = 0.5f;
  std::vector<float> adv(4), ret(4);
  compute_gae(p.input(), g, l, adv.data(), ret.data());
  // Hand computation.
  const double d3 = 4.0 + 0.5 * -3.0 - 2.0;   // buffer end: bootstrap V(s_T) = -3
  const double d2 = 3.0 + 0.5 * 2.0 - -1.0;   // continuing
  const double d1 = 2.0 + 0.5 * 10.0 - 0.25;  // truncated: V(s'_1) = 10, not V(s_2) = -1
  const double d0 = 1.0 + 0.5 * 0.25 - 0.5;
  EXPECT_NEAR(adv[3], d3, 1e-6);
  EXPECT_NEAR(adv[2], d2 + 0.25 * d3, 1e-6);
  EXPECT_NEAR(adv[1], d1, 1e-6);  // trace cut at the episode end
  EXPECT_NEAR(adv[0], d0 + 0.25 * d1, 1e-6);
  EXPECT_NEAR(ret[1], d1 + 0.25, 1e-6);
}

TEST(Gae, TerminationUsesZeroValueAndWinsOverTruncation) {
  Problem p(3, 1, 1);
  p.rewards = {1.0f, 2.0f, 3.0f};
  p.values = {0.5f, 0.25f, -1.0f};
  p.trunc_values = {7.0f, 7.0f, 7.0f};
  p.last_values = {9.0f};
  p.terminated = {0, 1, 0};
  p.truncated = {0, 1, 0};  // both set at step 1: termination wins
  std::vector<float> adv(3);
  compute_gae(p.input(), 0.9f, 0.8f, adv.data(), nullptr);
  const double d1 = 2.0 - 0.25;
  EXPECT_NEAR(adv[1], d1, 1e-6);
  EXPECT_NEAR(adv[0], 1.0 + 0.9 * 0.25 - 0.5 + 0.72 * d1, 1e-6);
  EXPECT_NEAR(adv[2], 3.0 + 0.9 * 9.0 + 1.0, 1e-6);
}

TEST(Gae, EpisodeEndingMidBufferIsolatesEpisodes) {
  Problem p(10, 6, 3);
  p.randomise(3, 0.0, 0.0);
  p.truncated[4 * 2 + 1] = 1;   // env 1 truncates at step 4
  p.terminated[6 * 2 + 0] = 1;  // env 0 terminates at step 6
  std::vector<float> a(p.T * p.R), b(p.T * p.R);
  compute_gae(p.input(), 0.99f, 0.95f, a.data(), nullptr);
  // Changing everything after the end (rewards, values of the next episode) must not change
  // advantages up to and including the ending step.
  Problem q = p;
  for (int t = 5; t < p.T; ++t) {
    for (int r = 3; r < 6; ++r) {
      q.rewards[t * p.R + r] += 5.0f;
      q.values[t * p.R + r] -= 3.0f;
    }
  }
  for (int t = 7; t < p.T; ++t) {
    for (int r = 0; r < 3; ++r) q.rewards[t * p.R + r] += 5.0f;
  }
  compute_gae(q.input(), 0.99f, 0.95f, b.data(), nullptr);
  for (int t = 0; t <= 4; ++t) {
    for (int r = 3; r < 6; ++r) EXPECT_EQ(a[t * p.R + r], b[t * p.R + r]) << t << "," << r;
  }
  for (int t = 0; t <= 6; ++t) {
    for (int r = 0; r < 3; ++r) EXPECT_EQ(a[t * p.R + r], b[t * p.R + r]) << t << "," << r;
  }
  // And it did change the later episode (the test can fail).
  EXPECT_NE(a[5 * p.R + 3], b[5 * p.R + 3]);
}

TEST(Gae, LambdaZeroIsOneStepTemporalDifference) {
  Problem p(12, 6, 3);
  p.randomise(7, 0.1, 0.1);
  std::vector<float> adv(p.T * p.R);
  compute_gae(p.input(), 0.95f, 0.0f, adv.data(), nullptr);
  for (int t = 0; t < p.T; ++t) {
    for (int r = 0; r < p.R; ++r) {
      const double td = p.rewards[t * p.R + r] + 0.95 * p.next_value(t, r) -
                        static_cast<double>(p.values[t * p.R + r]);
      EXPECT_NEAR(adv[t * p.R + r], td, 1e-5);
    }
  }
}

TEST(Gae, LambdaOneIsMonteCarloReturnMinusValue) {
  Problem p(15, 6, 3);
  p.randomise(9, 0.07, 0.1);
  std::vector<float> adv(p.T * p.R), ret(p.T * p.R), mc(p.T * p.R);
  compute_gae(p.input(), 0.9f, 1.0f, adv.data(), ret.data());
  compute_discounted_returns(p.input(), 0.9f, mc.data());
  const auto ref = reference_returns(p, 0.9);
  for (int i = 0; i < p.T * p.R; ++i) {
    EXPECT_NEAR(ret[i], ref[i], 1e-4) << i;
    EXPECT_NEAR(mc[i], ref[i], 1e-4) << i;
  }
}

TEST(DiscountedReturns, BootstrapsAtTruncationAndBufferEndOnly) {
  Problem p(3, 1, 1);
  p.rewards = {1.0f, 1.0f, 1.0f};
  p.values = {0.0f, 0.0f, 0.0f};
  p.trunc_values = {0.0f, 4.0f, 0.0f};
  p.last_values = {8.0f};
  p.terminated = {0, 0, 0};
  p.truncated = {0, 1, 0};
  std::vector<float> ret(3);
  compute_discounted_returns(p.input(), 0.5f, ret.data());
  EXPECT_FLOAT_EQ(ret[2], 1.0f + 0.5f * 8.0f);
  EXPECT_FLOAT_EQ(ret[1], 1.0f + 0.5f * 4.0f);
  EXPECT_FLOAT_EQ(ret[0], 1.0f + 0.5f * 3.0f);
  p.terminated = {0, 1, 0};
  compute_discounted_returns(p.input(), 0.5f, ret.data());
  EXPECT_FLOAT_EQ(ret[1], 1.0f);
  EXPECT_FLOAT_EQ(ret[0], 1.5f);
}

}  // namespace
}  // namespace mf::rl
