#include "operators/nn/gemm.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "operators/nn/simd.h"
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

// The order of operations gemm_kernels.cc promises for every element, written out here
// independently of it: a fused multiply-add chain over p from 0, then + C, or + bias (0 without
// one) and x86's max(v, 0); K = 0 and the transposed narrow case as that file describes.
void reference_gemm(int M, int N, int K, const float* A, std::ptrdiff_t sai, std::ptrdiff_t sap,
                    const float* B, std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc, bool acc,
                    const float* bias, bool relu) {
  const bool transposed_narrow = K > 0 && N <= 16 && sai == 1 && M >= 32 && M * N <= 16 * 512;
  for (int i = 0; i < M; ++i)
    for (int j = 0; j < N; ++j) {
      float* c = C + i * ldc + j;
      if (K == 0) {
        if (!acc) *c = relu ? std::max(bias ? bias[j] : 0.0f, 0.0f) : (bias ? bias[j] : 0.0f);
        continue;
      }
      float s = 0.0f;
      for (int p = 0; p < K; ++p) s = std::fma(A[i * sai + p * sap], B[p * ldb + j], s);
      if (transposed_narrow) {
        s = s + 0.0f;  // the scratch tile's epilogue
        if (acc) {
          *c += s;
        } else {
          s += bias ? bias[j] : 0.0f;
          *c = relu ? std::max(s, 0.0f) : s;
        }
      } else if (acc) {
        *c = s + *c;
      } else {
        s = s + (bias ? bias[j] : 0.0f);
        *c = relu ? (s > 0.0f ? s : 0.0f) : s;
      }
    }
}

// Every SIMD target the machine has (forced through the dispatch mask) gives the reference's
// bits: every tile shape and column tail of the 256- and 512-bit kernels, both A layouts (the
// transposed narrow case included), all three epilogues.
TEST(Gemm, EverySimdTargetGivesTheBitsOfTheReferenceOrder) {
  const std::vector<std::string> targets = simd::available();
  ASSERT_FALSE(targets.empty());
  struct BestTargetAfterwards {  // also when an assertion ends the test early
    ~BestTargetAfterwards() { (void)simd::use("best"); }
  } restore;
  int compared = 0;
  for (int M : {1, 5, 6, 7, 13, 40})
    for (int N : {1, 5, 8, 9, 16, 17, 33, 64, 65, 130})
      for (int K : {0, 1, 3, 18, 64}) {
        const uint64_t s = static_cast<uint64_t>(M * 7919 + N * 31 + K);
        for (int transposed = 0; transposed < 2; ++transposed)
          for (int mode = 0; mode < 3; ++mode) {  // 0: =, 1: +=, 2: = + bias + relu
            Mat<float> a = transposed ? random_mat<float>(K, M, s) : random_mat<float>(M, K, s);
            Mat<float> b = random_mat<float>(K, N, s + 1), c0 = random_mat<float>(M, N, s + 2);
            Mat<float> bias = random_mat<float>(1, N, s + 3);
            const std::ptrdiff_t sai = transposed ? 1 : K, sap = transposed ? M : 1;
            const float* bp = mode == 2 ? bias.data() : nullptr;
            Mat<float> want = c0;
            reference_gemm(M, N, K, a.data(), sai, sap, b.data(), N, want.data(), N, mode == 1, bp,
                           mode == 2);
            for (const std::string& t : targets) {
              ASSERT_TRUE(simd::use(t).ok()) << t;
              EXPECT_EQ(simd::target(), t);
              Mat<float> got = c0;
              gemm<float>(M, N, K, a.data(), sai, sap, b.data(), N, got.data(), N, mode == 1,
                          GemmEpilogue{bp, mode == 2});
              ASSERT_EQ(std::memcmp(got.data(), want.data(), sizeof(float) * M * N), 0)
                  << t << ": M " << M << " N " << N << " K " << K << " transposed " << transposed
                  << " mode " << mode;
              ++compared;
            }
          }
      }
  EXPECT_EQ(compared, 6 * 10 * 5 * 6 * static_cast<int>(targets.size()));
#if defined(__x86_64__)
  // Every x86-64-v2 machine has SSE4, so at least the scalar-FMA target and one other compare.
  EXPECT_GE(targets.size(), 2u) << simd::describe();
#endif
}

TEST(Gemm, AnUnknownSimdTargetIsRefusedNamingTheChoices) {
  const Status s = simd::use("avx9000");
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("'avx9000'"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find(simd::available().front()), std::string::npos) << s.message();
  EXPECT_EQ(simd::describe().find("restricted"), std::string::npos) << simd::describe();
}

}  // namespace
}  // namespace mf::nn
