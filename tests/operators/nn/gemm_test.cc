#include "operators/nn/gemm.h"

#include <gtest/gtest.h>

#include <vector>

#include "tests/operators/nn/test_util.h"

namespace mf::nn {
namespace {

using testing::random_int;
using testing::random_mat;

// Every micro-kernel shape (1-6 rows, 1-4 vectors, column tails), both A layouts, with and
// without accumulation, bias and ReLU, against a double reference.
TEST(Gemm, FloatKernelMatchesADoubleReference) {
  int cases = 0;
  for (int M : {0, 1, 5, 6, 7, 13, 40})
    for (int N : {1, 5, 16, 17, 33, 64, 65, 130})
      for (int K : {0, 1, 3, 18, 64}) {
        const uint64_t s = static_cast<uint64_t>(M * 10007 + N * 101 + K);
        for (int transposed = 0; transposed < 2; ++transposed)
          for (int mode = 0; mode < 3; ++mode) {  // 0: =, 1: += , 2: = + bias + relu
            Mat<double> a = transposed ? random_mat<double>(K, M, s) : random_mat<double>(M, K, s);
            Mat<double> b = random_mat<double>(K, N, s + 1), c0 = random_mat<double>(M, N, s + 2);
            Mat<double> bias = random_mat<double>(1, N, s + 3);
            Mat<double> ad = transposed ? Mat<double>(a.transpose()) : a;
            Mat<double> ref = ad * b;
            if (mode == 1) ref += c0;
            if (mode == 2) ref = (ref.rowwise() + bias.row(0)).cwiseMax(0.0);
            Mat<float> af = a.cast<float>(), bf = b.cast<float>(), cf = c0.cast<float>(),
                       biasf = bias.cast<float>();
            GemmEpilogue ep;
            if (mode == 2) {
              ep.bias = biasf.data();
              ep.relu = true;
            }
            const std::ptrdiff_t sai = transposed ? 1 : K, sap = transposed ? M : 1;
            gemm<float>(M, N, K, af.data(), sai, sap, bf.data(), N, cf.data(), N, mode == 1, ep);
            Mat<double> cd = c0;
            gemm<double>(M, N, K, a.data(), sai, sap, b.data(), N, cd.data(), N, mode == 1,
                         GemmEpilogue{mode == 2 ? static_cast<const void*>(bias.data()) : nullptr,
                                      mode == 2});
            for (int i = 0; i < M; ++i)
              for (int j = 0; j < N; ++j) {
                ASSERT_NEAR(cf(i, j), ref(i, j), 1e-4 * (1 + K)) << M << " " << N << " " << K;
                ASSERT_NEAR(cd(i, j), ref(i, j), 1e-12 * (1 + K));
              }
            ++cases;
          }
      }
  EXPECT_EQ(cases, 7 * 8 * 5 * 6);
}

TEST(Gemm, WritesOnlyInsideTheDestinationBlock) {
  // C is a 5 x 20 block of a 7 x 24 buffer: the guard cells around it must stay untouched.
  Mat<float> buf = Mat<float>::Constant(7, 24, 42.0f);
  Mat<float> a = random_mat<float>(5, 3, 1), b = random_mat<float>(3, 20, 2);
  gemm<float>(5, 20, 3, a.data(), 3, 1, b.data(), 20, buf.data() + 24 + 2, 24, false);
  for (int i = 0; i < 7; ++i)
    for (int j = 0; j < 24; ++j)
      if (i < 1 || i > 5 || j < 2 || j > 21) {
        EXPECT_EQ(buf(i, j), 42.0f) << i << " " << j;
      }
  Mat<float> ref = a * b;
  EXPECT_TRUE(buf.block(1, 2, 5, 20).isApprox(ref, 1e-5f));
  (void)random_int;
}

}  // namespace
}  // namespace mf::nn
