#include "operators/rl/minibatch.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <numeric>
#include <vector>

namespace mf::rl {
namespace {

std::vector<int32_t> perm(const MinibatchSampler& s) {
  return std::vector<int32_t>(s.permutation().begin(), s.permutation().end());
}

TEST(MinibatchSampler, ShuffleIsAPermutation) {
  MinibatchSampler s(1000, 4);
  s.shuffle(7, 3, 1);
  auto p = perm(s);
  std::vector<int32_t> id(1000);
  std::iota(id.begin(), id.end(), 0);
  EXPECT_NE(p, id);
  std::sort(p.begin(), p.end());
  EXPECT_EQ(p, id);
}

TEST(MinibatchSampler, DeterministicByKeyAndIndependentOfHistory) {
  MinibatchSampler a(500, 5), b(500, 5);
  a.shuffle(1, 2, 3);
  b.shuffle(9, 9, 9);  // different history
  b.shuffle(1, 2, 3);
  EXPECT_EQ(perm(a), perm(b));
}

TEST(MinibatchSampler, DiffersByEpochUpdateAndSeed) {
  MinibatchSampler s(500, 5);
  s.shuffle(1, 2, 3);
  const auto base = perm(s);
  s.shuffle(1, 2, 4);
  EXPECT_NE(perm(s), base);
  s.shuffle(1, 3, 3);
  EXPECT_NE(perm(s), base);
  s.shuffle(2, 2, 3);
  EXPECT_NE(perm(s), base);
}

TEST(MinibatchSampler, MinibatchesPartitionThePermutationWithNearEqualSizes) {
  MinibatchSampler s(103, 4);
  s.shuffle(5, 0, 0);
  EXPECT_EQ(s.max_minibatch_size(), 26);
  std::vector<int32_t> joined;
  for (int m = 0; m < 4; ++m) {
    const auto mb = s.minibatch(m);
    EXPECT_EQ(static_cast<int>(mb.size()), m < 3 ? 26 : 25);
    joined.insert(joined.end(), mb.begin(), mb.end());
  }
  EXPECT_EQ(joined, perm(s));
}

// Where sample 0 lands over many keys should be uniform: chi-square over 10 positions.
TEST(MinibatchSampler, PositionOfAnElementIsUniformAcrossKeys) {
  const int n = 10, trials = 20000;
  MinibatchSampler s(n, 1);
  std::vector<int> count(n, 0);
  for (int k = 0; k < trials; ++k) {
    s.shuffle(42, k, 0);
    const auto p = s.permutation();
    ++count[std::find(p.begin(), p.end(), 0) - p.begin()];
  }
  double chi2 = 0.0;
  const double expected = static_cast<double>(trials) / n;
  for (int c : count) chi2 += (c - expected) * (c - expected) / expected;
  EXPECT_LT(chi2, 27.88);  // p = 0.001 for 9 degrees of freedom
}

TEST(GatherRows, CopiesSelectedRowsInIndexOrder) {
  const std::vector<float> src = {0, 1, 10, 11, 20, 21, 30, 31};
  const std::vector<int32_t> idx = {3, 0, 3};
  std::vector<float> dst(6);
  gather_rows(src.data(), 2, idx, dst.data());
  EXPECT_EQ(dst, (std::vector<float>{30, 31, 0, 1, 30, 31}));
  const std::vector<int32_t> isrc = {5, 6, 7, 8};
  std::vector<int32_t> idst(3);
  gather_rows(isrc.data(), 1, idx, idst.data());
  EXPECT_EQ(idst, (std::vector<int32_t>{8, 5, 8}));
}

}  // namespace
}  // namespace mf::rl
