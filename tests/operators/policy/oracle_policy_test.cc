#include "operators/policy/oracle_policy.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "operators/env/simple_spread.h"
#include "operators/metrics/episode_metrics.h"
#include "operators/policy/assignment.h"
#include "operators/policy/random_policy.h"

namespace mf::policy {
namespace {

struct Coverage {
  double within_01 = 0.0;   // landmarks_covered, mean over episodes
  double within_015 = 0.0;  // landmarks_covered_tau
  double collision_rate = 0.0;
  double raw_return = 0.0;
};

// Runs `envs` episodes at once (env e of the batch is episode e) and averages the metrics.
Coverage run(int agents, int envs, int steps, bool oracle, uint64_t seed) {
  env::SpreadConfig c;
  c.agents = agents;
  c.envs = envs;
  c.max_cycles = steps;
  c.local_ratio = 0.5;
  env::SimpleSpread sim(c);
  AssignmentOracle o(envs, agents);
  RandomPolicy r(seed, agents);
  metrics::EpisodeAccumulator acc(envs, agents);
  std::vector<int32_t> actions(static_cast<size_t>(envs) * agents);
  sim.reset(seed, 0);
  acc.reset();
  if (oracle) o.assign_rows(sim, 0, envs);
  for (int t = 0; t < steps; ++t) {
    if (oracle) {
      o.act_rows(sim, 0, envs, actions.data());
    } else {
      r.act_rows(0, t, 0, envs, actions.data());
    }
    EXPECT_EQ(sim.check_actions(actions.data(), 0, envs), "");
    sim.step(actions.data());
    acc.add_step({sim.global_reward(), sim.local_reward(), sim.colliding_pairs(),
                  sim.landmark_nearest_distance(), nullptr});
  }
  Coverage out;
  for (int e = 0; e < envs; ++e) {
    const metrics::EpisodeMetrics m = acc.result(e);
    EXPECT_EQ(m.steps, steps);
    out.within_01 += m.landmarks_covered / envs;
    out.within_015 += m.landmarks_covered_tau / envs;
    out.collision_rate += m.collision_rate / envs;
    out.raw_return += m.raw_return / envs;
  }
  return out;
}

// The bar: N = 3, 75 steps, 200 episodes, at the last step. (Measured 0.96 / 0.99.)
TEST(AssignmentOracle, CoversLandmarksAtTheLastStep) {
  const Coverage c = run(3, 200, 75, /*oracle=*/true, 20240601);
  EXPECT_GE(c.within_015, 0.90);
  EXPECT_GE(c.within_01, 0.75);
  EXPECT_LT(c.collision_rate, 0.02);  // contact-aware: rarely overlaps (measured ~0.005)
  EXPECT_GT(c.raw_return, -15.0);     // stop-point controllers reach about -15.3
}

TEST(RandomPolicy, CoversFewLandmarks) {
  const Coverage c = run(3, 200, 75, /*oracle=*/false, 20240601);
  EXPECT_LT(c.within_01, 0.10);
  EXPECT_LT(c.within_015, 0.10);
}

TEST(AssignmentOracle, WorksForOneAgent) {
  const Coverage c = run(1, 100, 25, true, 5);
  EXPECT_GE(c.within_01, 0.95);
  EXPECT_EQ(c.collision_rate, 0.0);
}

TEST(AssignmentOracle, WorksForFiveAgents) {
  const Coverage c = run(5, 100, 75, true, 5);
  EXPECT_GE(c.within_015, 0.85);  // measured ~0.98 over 1000 episodes
  EXPECT_GE(c.within_01, 0.70);   // measured ~0.92
}

TEST(AssignmentOracle, AssignsByMinimumTotalDistance) {
  env::SpreadConfig c;
  c.agents = 4;
  c.envs = 50;
  env::SimpleSpread sim(c);
  sim.reset(3, 1);
  AssignmentOracle o(c.envs, c.agents);
  o.assign_rows(sim, 0, c.envs);
  for (int e = 0; e < c.envs; ++e) {
    double cost[16];
    for (int i = 0; i < 4; ++i) {
      for (int l = 0; l < 4; ++l) {
        const double dx = sim.agent_x()[e * 4 + i] - sim.landmark_x()[e * 4 + l];
        const double dy = sim.agent_y()[e * 4 + i] - sim.landmark_y()[e * 4 + l];
        cost[i * 4 + l] = std::sqrt(dx * dx + dy * dy);
      }
    }
    int32_t best[4];
    const double optimum = solve_assignment_brute_force(4, cost, best);
    double total = 0.0;
    for (int i = 0; i < 4; ++i) total += cost[i * 4 + o.assignment()[e * 4 + i]];
    EXPECT_NEAR(total, optimum, 1e-12) << "env " << e;
  }
}

TEST(AssignmentOracle, SteersALoneAgentToRestOnItsLandmark) {
  env::SpreadConfig c;
  c.agents = 1;
  c.envs = 1;
  c.max_cycles = 60;
  env::SimpleSpread sim(c);
  const double agent[2] = {-0.8, 0.6};
  const double vel[2] = {0.0, 0.0};
  const double landmark[2] = {0.7, -0.45};
  sim.set_state(0, agent, vel, landmark);
  AssignmentOracle o(1, 1);
  o.assign_rows(sim, 0, 1);
  int32_t a = 0;
  double worst_late = 0.0;
  for (int t = 0; t < 60; ++t) {
    o.act_rows(sim, 0, 1, &a);
    sim.step(&a);
    if (t >= 30) worst_late = std::max(worst_late, sim.landmark_nearest_distance()[0]);
  }
  // Within 30 steps it is there, and it stays within 0.1 (it dithers; it cannot stand still off
  // the 0.2 lattice of rest points).
  EXPECT_LT(worst_late, 0.1);
  EXPECT_LT(std::abs(sim.agent_vx()[0]) + std::abs(sim.agent_vy()[0]), 1.0);
}

TEST(AssignmentOracle, DoesNotDependOnTheRowSplit) {
  env::SpreadConfig c;
  c.agents = 3;
  c.envs = 9;
  env::SimpleSpread a(c), b(c);
  a.reset(4, 2);
  b.reset(4, 2);
  AssignmentOracle oa(c.envs, c.agents), ob(c.envs, c.agents);
  oa.assign_rows(a, 0, 9);
  ob.assign_rows(b, 0, 4);
  ob.assign_rows(b, 4, 9);
  std::vector<int32_t> x(27), y(27);
  for (int t = 0; t < 25; ++t) {
    oa.act_rows(a, 0, 9, x.data());
    ob.act_rows(b, 5, 9, y.data());
    ob.act_rows(b, 0, 5, y.data());
    ASSERT_EQ(x, y) << "step " << t;
    a.step(x.data());
    b.step(y.data());
  }
}

TEST(AssignmentOracle, ClampsTheHorizon) {
  OracleOptions opt;
  opt.horizon = 99;
  EXPECT_EQ(AssignmentOracle(1, 3, opt).options().horizon, AssignmentOracle::kMaxHorizon);
  opt.horizon = 0;
  EXPECT_EQ(AssignmentOracle(1, 3, opt).options().horizon, 1);
}

}  // namespace
}  // namespace mf::policy
