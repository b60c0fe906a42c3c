// Full metric tables of the two reference policies (N = 3, local_ratio 0.5, 1000 episodes), as
// docs/results.md "Reference policies" quotes them. Run:
//   build/metrics/tests/operators/policy/mf_policy_tests --gtest_filter='ReferencePolicies.*'
// The test also checks random against ../shared/design/targets.md within sampling error, which
// checks env and metrics together.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "operators/curriculum/shaping.h"
#include "operators/env/simple_spread.h"
#include "operators/metrics/episode_metrics.h"
#include "operators/metrics/results_table.h"
#include "operators/metrics/statistics.h"
#include "operators/policy/oracle_policy.h"
#include "operators/policy/random_policy.h"

namespace mf::policy {
namespace {

constexpr int kAgents = 3;
// 1000 by default; MF_REFERENCE_EPISODES=<n> runs a larger sample (the tolerances scale with it).
int episodes() {
  static const int n = [] {
    const char* v = std::getenv("MF_REFERENCE_EPISODES");
    const int parsed = v != nullptr ? std::atoi(v) : 0;
    return parsed > 0 ? parsed : 1000;
  }();
  return n;
}
constexpr uint64_t kSeed = 1;

// episodes() episodes as one batch of envs; shaped rewards use the final curriculum tau = 0.15.
std::vector<metrics::EpisodeMetrics> evaluate(bool oracle, int steps) {
  const int n_episodes = episodes();
  env::SpreadConfig c;
  c.agents = kAgents;
  c.envs = n_episodes;
  c.max_cycles = steps;
  c.local_ratio = 0.5;
  env::SimpleSpread sim(c);
  AssignmentOracle o(n_episodes, kAgents);
  RandomPolicy r(kSeed, kAgents);
  metrics::EpisodeAccumulator acc(n_episodes, kAgents);
  std::vector<int32_t> actions(n_episodes * kAgents);
  std::vector<double> shaped(n_episodes * kAgents);
  sim.reset(kSeed, 0);
  acc.reset();
  if (oracle) o.assign_rows(sim, 0, n_episodes);
  for (int t = 0; t < steps; ++t) {
    if (oracle) {
      o.act_rows(sim, 0, n_episodes, actions.data());
    } else {
      r.act_rows(0, t, 0, n_episodes, actions.data());
    }
    sim.step(actions.data());
    curriculum::shape_rewards_rows(kAgents, 0, n_episodes, sim.landmark_nearest_distance(),
                                   sim.rewards(), 0.15, {}, shaped.data());
    acc.add_step({sim.global_reward(), sim.local_reward(), sim.colliding_pairs(),
                  sim.landmark_nearest_distance(), shaped.data()});
  }
  std::vector<metrics::EpisodeMetrics> out(n_episodes);
  acc.results_rows(0, n_episodes, out.data());
  return out;
}

// |mean - reference| within 4 combined standard errors: ours over episodes(), the reference's
// over 1000 episodes (both sampled, similar spread).
void expect_agrees(const std::vector<metrics::EpisodeMetrics>& eps, metrics::Metric m,
                   double reference) {
  const metrics::Summary s = metrics::summarize(metrics::metric_values(eps, m));
  const double se = s.std / std::sqrt(static_cast<double>(s.n));
  const double se_reference = s.std / std::sqrt(1000.0);
  EXPECT_NEAR(s.mean, reference, 4.0 * std::sqrt(se * se + se_reference * se_reference))
      << metrics::metric_name(m);
}

double mean_of(const std::vector<metrics::EpisodeMetrics>& eps, metrics::Metric m) {
  return metrics::summarize(metrics::metric_values(eps, m)).mean;
}

TEST(ReferencePolicies, PrintsMetricTablesAndRandomMatchesTargets) {
  using metrics::Metric;
  std::string doc;
  for (int steps : {25, 75}) {
    const auto random = evaluate(false, steps);
    const auto oracle = evaluate(true, steps);
    metrics::AlgorithmResult a{"random", {random}};
    metrics::AlgorithmResult b{"oracle", {oracle}};
    doc += "\n";
    doc += std::to_string(steps);
    doc += " steps, N = 3, local_ratio 0.5, ";
    doc += std::to_string(episodes());
    doc += " episodes (env seed 1), mean ± sample std (n − 1):\n\n";
    doc += metrics::format_metric_matrix({a, b});
    if (steps == 25) {
      expect_agrees(random, Metric::kRawReturn, -26.30);
      expect_agrees(random, Metric::kLandmarksCovered, 0.010);
      expect_agrees(random, Metric::kMinLandmarkDistance, 0.761);
    } else {
      expect_agrees(random, Metric::kRawReturn, -95.12);
      expect_agrees(random, Metric::kLandmarksCovered, 0.008);
      expect_agrees(random, Metric::kMinLandmarkDistance, 1.014);
    }
    // The oracle is at least as good as the contact-aware lookahead of targets.md, minus noise.
    EXPECT_GE(mean_of(oracle, Metric::kLandmarksCovered), 0.93);
    EXPECT_LE(mean_of(oracle, Metric::kMinLandmarkDistance), 0.045);
    EXPECT_GE(mean_of(oracle, Metric::kRawReturn), steps == 25 ? -7.5 : -10.5);
  }
  std::printf("%s\n", doc.c_str());
}

}  // namespace
}  // namespace mf::policy
