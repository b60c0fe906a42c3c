// The accumulator fed from the real environment agrees with metrics recomputed from the env's
// state and rewards.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "base/counter_rng.h"
#include "operators/env/simple_spread.h"
#include "operators/metrics/episode_metrics.h"

namespace mf::metrics {
namespace {

TEST(EpisodeAccumulatorWithEnv, ReportsRawReturnAtHalfLocalRatioWhateverTheTrainingRatio) {
  constexpr int kEnvs = 16;
  constexpr int kN = 3;
  constexpr int kSteps = 25;
  env::SpreadConfig c;
  c.agents = kN;
  c.envs = kEnvs;
  c.max_cycles = kSteps;
  c.local_ratio = 1.0;  // training-time lambda; raw_return must still use 0.5
  env::SimpleSpread sim(c);
  sim.reset(8, 0);
  EpisodeAccumulator acc(kEnvs, kN);
  acc.reset();
  std::vector<int32_t> actions(kEnvs * kN);
  std::vector<double> raw(kEnvs, 0.0), dist_sum(kEnvs, 0.0), collisions(kEnvs, 0.0);
  std::vector<double> last_min(kEnvs, 0.0), last_cov(kEnvs, 0.0);
  for (int t = 0; t < kSteps; ++t) {
    const rng::StreamKey key = rng::StreamKey::make(8, rng::stream_id("test.actions"), 0, t);
    for (int k = 0; k < kEnvs * kN; ++k) actions[k] = static_cast<int32_t>(key.below(5, k, 0, 0));
    sim.step(actions.data());
    acc.add_step({sim.global_reward(), sim.local_reward(), sim.colliding_pairs(),
                  sim.landmark_nearest_distance(), nullptr});
    for (int e = 0; e < kEnvs; ++e) {
      double mean_r = 0.0;
      for (int i = 0; i < kN; ++i) mean_r += sim.reward_at(e, i, 0.5) / kN;
      raw[e] += mean_r;
      // D_l and overlapping pairs recomputed from positions.
      double sum_d = 0.0;
      int covered = 0;
      for (int l = 0; l < kN; ++l) {
        double d = 1e300;
        for (int i = 0; i < kN; ++i) {
          const double dx = sim.agent_x()[e * kN + i] - sim.landmark_x()[e * kN + l];
          const double dy = sim.agent_y()[e * kN + i] - sim.landmark_y()[e * kN + l];
          d = std::min(d, std::sqrt(dx * dx + dy * dy));
        }
        sum_d += d;
        covered += d < 0.1 ? 1 : 0;
      }
      int pairs = 0;
      for (int i = 0; i < kN; ++i) {
        for (int j = i + 1; j < kN; ++j) {
          const double dx = sim.agent_x()[e * kN + i] - sim.agent_x()[e * kN + j];
          const double dy = sim.agent_y()[e * kN + i] - sim.agent_y()[e * kN + j];
          pairs += std::sqrt(dx * dx + dy * dy) < 0.3 ? 1 : 0;
        }
      }
      dist_sum[e] += sum_d / kN;
      collisions[e] += pairs;
      last_min[e] = sum_d / kN;
      last_cov[e] = static_cast<double>(covered) / kN;
    }
  }
  double total_collisions = 0.0;
  for (int e = 0; e < kEnvs; ++e) {
    const EpisodeMetrics m = acc.result(e);
    EXPECT_NEAR(m.raw_return, raw[e], 1e-9);
    EXPECT_NEAR(m.team_return, kN * raw[e], 1e-9);
    EXPECT_NEAR(m.min_landmark_distance, last_min[e], 1e-12);
    EXPECT_NEAR(m.mean_landmark_distance, dist_sum[e] / kSteps, 1e-12);
    EXPECT_DOUBLE_EQ(m.landmarks_covered, last_cov[e]);
    EXPECT_EQ(m.collisions, collisions[e]);
    EXPECT_NEAR(m.collision_rate, collisions[e] / 3.0 / kSteps, 1e-12);
    total_collisions += collisions[e];
  }
  EXPECT_GT(total_collisions, 0.0);  // the check above saw some collisions
}

}  // namespace
}  // namespace mf::metrics
