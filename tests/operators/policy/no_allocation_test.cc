// The per-step paths of policy, metrics and shaping never allocate (global operator new counts).
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>
#include <vector>

#include "operators/curriculum/shaping.h"
#include "operators/env/simple_spread.h"
#include "operators/metrics/episode_metrics.h"
#include "operators/policy/oracle_policy.h"
#include "operators/policy/random_policy.h"

namespace {
std::atomic<long> g_allocations{0};
}  // namespace

void* operator new(std::size_t size) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
  std::free(p);
}

namespace mf::policy {
namespace {

TEST(HotPaths, ActShapeAndAccumulateWithoutAllocating) {
  constexpr int kEnvs = 8;
  constexpr int kN = 4;
  env::SpreadConfig c;
  c.agents = kN;
  c.envs = kEnvs;
  c.max_cycles = 30;
  env::SimpleSpread sim(c);
  AssignmentOracle oracle(kEnvs, kN);
  RandomPolicy random(3, kN);
  metrics::EpisodeAccumulator acc(kEnvs, kN);
  std::vector<int32_t> actions(kEnvs * kN);
  std::vector<double> shaped(kEnvs * kN);
  sim.reset(3, 0);
  acc.reset();
  oracle.assign_rows(sim, 0, kEnvs);
  sim.step(actions.data());  // the env's own per-thread scratch is sized on its first step
  long during = 0;
  for (int t = 1; t < 30; ++t) {
    const long before = g_allocations.load();
    if (t % 2 == 0) {
      oracle.act_rows(sim, 0, kEnvs, actions.data());
    } else {
      random.act_rows(0, t, 0, kEnvs, actions.data());
    }
    const long after_act = g_allocations.load();
    sim.step(actions.data());
    const long after_step = g_allocations.load();
    curriculum::shape_rewards_rows(kN, 0, kEnvs, sim.landmark_nearest_distance(), sim.rewards(),
                                   0.15, {}, shaped.data());
    acc.add_step({sim.global_reward(), sim.local_reward(), sim.colliding_pairs(),
                  sim.landmark_nearest_distance(), shaped.data()});
    const metrics::EpisodeMetrics m = acc.result(0);
    (void)m;
    during += (after_act - before) + (g_allocations.load() - after_step);
  }
  EXPECT_EQ(during, 0);
  // The counter works: constructing an accumulator allocates.
  const long before = g_allocations.load();
  metrics::EpisodeAccumulator other(kEnvs, kN);
  EXPECT_GT(g_allocations.load(), before);
}

}  // namespace
}  // namespace mf::policy
