// e^x for the nn ops, the same bits on every SIMD target (vector_math.h). Compiled for the
// x86-64-v2 baseline like gemm_kernels.cc, so that Highway builds every target into it.
//
// The method, the same sequence of IEEE operations in every lane and in the scalar loop:
//   x clamped to [-104, 89];  n = round-to-even(x log2 e);
//   r = (x - n ln2_hi) - n ln2_lo          two fused multiply-adds (|r| <= 0.347)
//   p = Taylor polynomial of e^r to degree 7, Horner with fused multiply-adds
//       (truncation error < 8e-9 relative, well under half an ulp)
//   e^x = (p * 2^floor(n/2)) * 2^(n - floor(n/2))   two exact powers of two, so n from -150
//       to 128 needs no special case: overflow gives inf, the subnormal range rounds once more
//   NaN in, NaN out.
// Targets without a hardware FMA (SSSE3, SSE4) run the scalar loop with std::fma and
// std::nearbyint, which round like the instructions. No lane ever mixes with another, so vector
// width does not matter; the tail is computed as a whole vector from a padded copy.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "operators/nn/vector_math.cc"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include "operators/nn/vector_math.h"

HWY_BEFORE_NAMESPACE();
namespace mf::nn::HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

namespace exp_constants {
constexpr float kLo = -104.0f, kHi = 89.0f;
constexpr float kLog2e = 1.44269504088896341f;
constexpr float kLn2Hi = 0.693145751953125f;       // ln 2 to 12 bits short of full precision
constexpr float kLn2Lo = 1.42860682030941723e-6f;  // ln 2 - kLn2Hi
constexpr float kC[8] = {
    1.0f / 5040, 1.0f / 720, 1.0f / 120, 1.0f / 24, 1.0f / 6,
    0.5f,        1.0f,       1.0f};  // 1/7!, ..., 1/1!, 1/0!: Horner from the highest power
}  // namespace exp_constants

float exp_scalar(float x) {
  using namespace exp_constants;
  if (std::isnan(x)) return x;
  const float xc = x < kLo ? kLo : (x > kHi ? kHi : x);
  const float n = std::nearbyint(xc * kLog2e);
  float r = std::fma(-n, kLn2Hi, xc);
  r = std::fma(-n, kLn2Lo, r);
  float p = kC[0];
  for (int k = 1; k < 8; ++k) p = std::fma(p, r, kC[k]);
  const int32_t ni = static_cast<int32_t>(n);
  const int32_t n1 = ni >> 1, n2 = ni - n1;  // arithmetic shift: floor(n / 2)
  const uint32_t b1 = static_cast<uint32_t>(n1 + 127) << 23, b2 = static_cast<uint32_t>(n2 + 127)
                                                                  << 23;
  float s1, s2;
  std::memcpy(&s1, &b1, 4);
  std::memcpy(&s2, &b2, 4);
  return (p * s1) * s2;
}

#if HWY_ARCH_X86 && HWY_TARGET <= HWY_AVX2  // MulAdd is one fused instruction (gemm_kernels.cc)
using D = hn::ScalableTag<float>;
using V = hn::Vec<D>;

HWY_INLINE V exp_vec(V x) {
  using namespace exp_constants;
  const D d;
  const hn::RebindToSigned<D> di;
  const V xc = hn::Min(hn::Max(x, hn::Set(d, kLo)), hn::Set(d, kHi));
  const V n = hn::Round(hn::Mul(xc, hn::Set(d, kLog2e)));
  V r = hn::NegMulAdd(n, hn::Set(d, kLn2Hi), xc);
  r = hn::NegMulAdd(n, hn::Set(d, kLn2Lo), r);
  V p = hn::Set(d, kC[0]);
  for (int k = 1; k < 8; ++k) p = hn::MulAdd(p, r, hn::Set(d, kC[k]));
  const auto ni = hn::ConvertTo(di, n);
  const auto n1 = hn::ShiftRight<1>(ni);
  const auto n2 = hn::Sub(ni, n1);
  const auto bias = hn::Set(di, 127);
  const V s1 = hn::BitCast(d, hn::ShiftLeft<23>(hn::Add(n1, bias)));
  const V s2 = hn::BitCast(d, hn::ShiftLeft<23>(hn::Add(n2, bias)));
  return hn::IfThenElse(hn::IsNaN(x), x, hn::Mul(hn::Mul(p, s1), s2));
}

void ExpF32(const float* x, float* y, size_t n) {
  const D d;
  const size_t L = hn::Lanes(d);
  size_t i = 0;
  for (; i + L <= n; i += L) hn::StoreU(exp_vec(hn::LoadU(d, x + i)), d, y + i);
  if (i < n) {
    HWY_ALIGN float pad[HWY_MAX_BYTES / sizeof(float)] = {};
    std::memcpy(pad, x + i, (n - i) * sizeof(float));
    hn::Store(exp_vec(hn::Load(d, pad)), d, pad);
    std::memcpy(y + i, pad, (n - i) * sizeof(float));
  }
}
#else
void ExpF32(const float* x, float* y, size_t n) {
  for (size_t i = 0; i < n; ++i) y[i] = exp_scalar(x[i]);
}
#endif

}  // namespace mf::nn::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace mf::nn::kernels {

HWY_EXPORT(ExpF32);

void exp_f32(const float* x, float* y, size_t n) {
  HWY_DYNAMIC_DISPATCH(ExpF32)(x, y, n);
}

}  // namespace mf::nn::kernels
#endif
