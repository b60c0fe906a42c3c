#include "operators/policy/random_policy.h"

#include <gtest/gtest.h>

#include <vector>

#include "base/counter_rng.h"

namespace mf::policy {
namespace {

TEST(RandomPolicy, UsesThePolicyRandomStream) {
  const RandomPolicy p(11, 3);
  std::vector<int32_t> a(4 * 3);
  p.act_rows(5, 7, 0, 4, a.data());
  const rng::StreamKey key = rng::StreamKey::make(11, rng::stream_id("policy.random"), 5, 7);
  for (int e = 0; e < 4; ++e) {
    for (int i = 0; i < 3; ++i)
      EXPECT_EQ(a[e * 3 + i], static_cast<int32_t>(key.below(5, e, i, 0)));
  }
}

TEST(RandomPolicy, DoesNotDependOnTheRowSplit) {
  const RandomPolicy p(1, 4);
  std::vector<int32_t> whole(10 * 4, -1), split(10 * 4, -1);
  p.act_rows(2, 3, 0, 10, whole.data());
  p.act_rows(2, 3, 0, 3, split.data());
  p.act_rows(2, 3, 3, 10, split.data());
  EXPECT_EQ(whole, split);
}

TEST(RandomPolicy, WritesOnlyItsRows) {
  const RandomPolicy p(1, 2);
  std::vector<int32_t> a(3 * 2, -1);
  p.act_rows(0, 0, 1, 2, a.data());
  EXPECT_EQ(a[0], -1);
  EXPECT_EQ(a[1], -1);
  EXPECT_EQ(a[4], -1);
  EXPECT_EQ(a[5], -1);
  EXPECT_NE(a[2], -1);
}

TEST(RandomPolicy, IsRoughlyUniformAndChangesWithStepEpisodeAndSeed) {
  const RandomPolicy p(9, 3);
  std::vector<int32_t> a(1000 * 3);
  std::vector<int> counts(5, 0);
  for (int step = 0; step < 10; ++step) {
    p.act_rows(0, step, 0, 1000, a.data());
    for (int32_t v : a) {
      ASSERT_GE(v, 0);
      ASSERT_LT(v, 5);
      ++counts[v];
    }
  }
  for (int c : counts) EXPECT_NEAR(c, 6000, 300);  // 30,000 draws; sd ~ 69
  std::vector<int32_t> b(a.size()), c(a.size()), d(a.size());
  p.act_rows(0, 8, 0, 1000, b.data());
  p.act_rows(1, 9, 0, 1000, c.data());
  RandomPolicy(10, 3).act_rows(0, 9, 0, 1000, d.data());
  EXPECT_NE(a, b);  // a holds step 9 of episode 0
  EXPECT_NE(a, c);
  EXPECT_NE(a, d);
}

}  // namespace
}  // namespace mf::policy
