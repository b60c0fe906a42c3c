#include "operators/policy/assignment.h"

#include <gtest/gtest.h>

#include <vector>

#include "base/counter_rng.h"

namespace mf::policy {
namespace {

TEST(SolveAssignment, FindsTheKnownOptimumOfASmallMatrix) {
  // Enumerating all six permutations by hand: the unique optimum is 1 + 2 + 2 = 5.
  const double cost[9] = {4, 1, 3,  //
                          2, 0, 5,  //
                          3, 2, 2};
  int32_t got[3];
  AssignmentWorkspace ws(3);
  EXPECT_DOUBLE_EQ(solve_assignment(3, cost, got, ws), 5.0);  // 1 + 2 + 2
  EXPECT_EQ(got[0], 1);
  EXPECT_EQ(got[1], 0);
  EXPECT_EQ(got[2], 2);
}

TEST(SolveAssignment, MatchesBruteForceOnRandomMatrices) {
  AssignmentWorkspace ws;
  for (int n = 1; n <= 7; ++n) {
    ws.resize(n);
    for (uint64_t trial = 0; trial < 200; ++trial) {
      const rng::StreamKey key =
          rng::StreamKey::make(3, rng::stream_id("test.assignment"), n, trial);
      std::vector<double> cost(static_cast<size_t>(n) * n);
      for (int k = 0; k < n * n; ++k) cost[k] = key.uniform(0, 0, k) * 3.0;
      std::vector<int32_t> fast(n), slow(n);
      const double a = solve_assignment(n, cost.data(), fast.data(), ws);
      const double b = solve_assignment_brute_force(n, cost.data(), slow.data());
      ASSERT_NEAR(a, b, 1e-12) << "n=" << n << " trial=" << trial;
      // The result is a permutation.
      std::vector<int> seen(n, 0);
      for (int i = 0; i < n; ++i) ++seen[fast[i]];
      for (int j = 0; j < n; ++j) ASSERT_EQ(seen[j], 1);
    }
  }
}

TEST(SolveAssignment, PrefersDistinctTargetsOverTheNearestOne) {
  // Both agents are nearest to landmark 0; the optimum still gives each its own landmark.
  const double cost[4] = {0.1, 0.5,  //
                          0.2, 1.0};
  int32_t got[2];
  AssignmentWorkspace ws(2);
  EXPECT_NEAR(solve_assignment(2, cost, got, ws), 0.7, 1e-15);
  EXPECT_EQ(got[0], 1);
  EXPECT_EQ(got[1], 0);
}

}  // namespace
}  // namespace mf::policy
