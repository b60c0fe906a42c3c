#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "bench/env_workload.h"

namespace mf::bench {
namespace {

TEST(EnvBench, RunsAndReportsJsonLine) {
  const EnvBenchResult r = run_env_bench(3, 300, 2, 0.01);
  EXPECT_EQ(r.agents, 3);
  EXPECT_EQ(r.envs, 300);
  EXPECT_EQ(r.threads, 2);
  EXPECT_GE(r.env_steps, 25 * 300);
  EXPECT_EQ(r.env_steps % 300, 0);
  EXPECT_GT(r.env_steps_per_s, 0.0);
  EXPECT_LT(r.checksum, 0.0);  // rewards of spread are negative (global term)
  const std::string j = env_bench_json(r);
  EXPECT_EQ(j.rfind("{\"bench\": \"env\", \"agents\": 3, \"envs\": 300, \"threads\": 2, "
                    "\"env_steps_per_s\": ",
                    0),
            0u)
      << j;
  EXPECT_EQ(j.back(), '}');
}

TEST(EnvBench, RandomActionsAreCounterBasedAndInRange) {
  std::vector<int32_t> a(40 * 3), b(40 * 3, -1);
  draw_random_actions(3, 0, 40, 9, 2, 5, a.data());
  draw_random_actions(3, 10, 40, 9, 2, 5, b.data());
  draw_random_actions(3, 0, 10, 9, 2, 5, b.data());
  EXPECT_EQ(a, b);  // any block split gives the same actions
  int hist[5] = {0, 0, 0, 0, 0};
  for (int32_t x : a) {
    ASSERT_GE(x, 0);
    ASSERT_LT(x, 5);
    ++hist[x];
  }
  for (int h : hist) EXPECT_GT(h, 5);
  draw_random_actions(3, 0, 40, 9, 2, 6, b.data());
  EXPECT_NE(a, b);  // next step differs
}

}  // namespace
}  // namespace mf::bench
