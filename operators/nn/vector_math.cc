// e^x, ln x and tanh x for the nn ops, the same bits on every SIMD target (vector_math.h).
// Compiled for the x86-64-v2 baseline like gemm_kernels.cc, so that Highway builds every target
// into it. Each function is one sequence of IEEE operations, written twice: once over Highway
// vectors (targets with a hardware FMA) and once as scalar code with std::fma and std::nearbyint,
// which round like the instructions (the SSSE3 / SSE4 loops and the one-value entry points).
//
// e^x:
//   x clamped to [-104, 89];  n = round-to-even(x log2 e);
//   r = (x - n ln2_hi) - n ln2_lo          two fused multiply-adds (|r| <= 0.347)
//   p = Taylor polynomial of e^r to degree 7, Horner with fused multiply-adds
//       (truncation error < 8e-9 relative, well under half an ulp)
//   e^x = (p * 2^floor(n/2)) * 2^(n - floor(n/2))   two exact powers of two, so n from -150
//       to 128 needs no special case: overflow gives inf, the subnormal range rounds once more
//   NaN in, NaN out.
// ln x:
//   subnormal x scaled by 2^23 first; x = 2^k m with m in [sqrt(1/2), sqrt(2)) from the bits;
//   f = m - 1 (exact); s = f / (2 + f); z = s^2;
//   ln m = 2s + 2s z (1/3 + z/5 + z^2/7 + z^3/9 + z^4/11)   (atanh series, |s| <= 0.1716, the
//       first omitted term is below 2^-30 relative)
//   ln x = k ln2_hi + (k ln2_lo + ln m);  x < 0 or NaN: NaN, 0: -inf, +inf: +inf.
// tanh x:
//   a = |x| < 0.5: a + a z P(z), z = a^2, P the Taylor series of tanh to x^17 (first omitted
//       term below 2^-30 relative);
//   else: 1 - 2 / (e^(2 min(a, 10)) + 1) with the e^x above (1 exactly from a = 9.02 on);
//   the sign of x copied onto either.
// No lane ever mixes with another, so vector width does not matter; the tail is computed as a
// whole vector from a padded copy.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>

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

namespace log_constants {
constexpr float kSqrtHalf = 0.70710678118654752f;
constexpr float kTwo23 = 8388608.0f;           // 2^23: scales a subnormal into the normal range
constexpr float kMinNormal = 1.17549435e-38f;  // 2^-126
// 1/11, 1/9, 1/7, 1/5, 1/3: Horner in z from the highest power.
constexpr float kC[5] = {1.0f / 11, 1.0f / 9, 1.0f / 7, 1.0f / 5, 1.0f / 3};
}  // namespace log_constants

float log_scalar(float x) {
  using namespace log_constants;
  if (std::isnan(x) || x < 0.0f) return std::numeric_limits<float>::quiet_NaN();
  if (x == 0.0f) return -std::numeric_limits<float>::infinity();
  if (std::isinf(x)) return x;
  int32_t k = 0;
  if (x < kMinNormal) {
    x *= kTwo23;
    k = -23;
  }
  uint32_t bits;
  std::memcpy(&bits, &x, 4);
  k += static_cast<int32_t>(bits >> 23) - 127;
  const uint32_t mb = (bits & 0x007fffffu) | 0x3f800000u;  // m in [1, 2)
  float m;
  std::memcpy(&m, &mb, 4);
  if (m > 2.0f * kSqrtHalf) {
    m *= 0.5f;
    k += 1;
  }
  const float f = m - 1.0f;
  const float s = f / (2.0f + f);
  const float z = s * s;
  float p = kC[0];
  for (int i = 1; i < 5; ++i) p = std::fma(p, z, kC[i]);
  const float s2 = s + s;
  const float lm = std::fma(s2 * z, p, s2);
  const float kf = static_cast<float>(k);
  return std::fma(kf, exp_constants::kLn2Hi, std::fma(kf, exp_constants::kLn2Lo, lm));
}

namespace tanh_constants {
constexpr float kSmall = 0.5f;  // below: the series; above: through e^(2|x|)
constexpr float kBig = 10.0f;   // tanh x rounds to 1 from x = 9.02 on
// Taylor coefficients of tanh x for x^17, x^15, ..., x^3 (2^2n (2^2n - 1) B_2n / (2n)!).
constexpr float kC[8] = {6404582.0f / 10854718875.0f,
                         -929569.0f / 638512875.0f,
                         21844.0f / 6081075.0f,
                         -1382.0f / 155925.0f,
                         62.0f / 2835.0f,
                         -17.0f / 315.0f,
                         2.0f / 15.0f,
                         -1.0f / 3.0f};
}  // namespace tanh_constants

float tanh_scalar(float x) {
  using namespace tanh_constants;
  if (std::isnan(x)) return x;
  const float a = std::fabs(x);
  if (a < kSmall) {
    const float z = a * a;
    float p = kC[0];
    for (int i = 1; i < 8; ++i) p = std::fma(p, z, kC[i]);
    return std::copysign(std::fma(a * z, p, a), x);  // odd: tanh(-0) = -0
  }
  const float e = exp_scalar(2.0f * std::min(a, kBig));
  return std::copysign(1.0f - 2.0f / (e + 1.0f), x);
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

HWY_INLINE V log_vec(V x) {
  using namespace log_constants;
  const D d;
  const hn::RebindToSigned<D> di;
  const hn::RebindToUnsigned<D> du;
  const auto tiny = hn::Lt(x, hn::Set(d, kMinNormal));
  const V xs = hn::IfThenElse(tiny, hn::Mul(x, hn::Set(d, kTwo23)), x);
  const auto bits = hn::BitCast(du, xs);
  auto k = hn::Sub(hn::BitCast(di, hn::ShiftRight<23>(bits)), hn::Set(di, 127));
  k = hn::IfThenElse(hn::RebindMask(di, tiny), hn::Sub(k, hn::Set(di, 23)), k);
  V m = hn::BitCast(d, hn::Or(hn::And(bits, hn::Set(du, 0x007fffffu)), hn::Set(du, 0x3f800000u)));
  const auto high = hn::Gt(m, hn::Set(d, 2.0f * kSqrtHalf));
  m = hn::IfThenElse(high, hn::Mul(m, hn::Set(d, 0.5f)), m);
  k = hn::IfThenElse(hn::RebindMask(di, high), hn::Add(k, hn::Set(di, 1)), k);
  const V f = hn::Sub(m, hn::Set(d, 1.0f));
  const V s = hn::Div(f, hn::Add(hn::Set(d, 2.0f), f));
  const V z = hn::Mul(s, s);
  V p = hn::Set(d, kC[0]);
  for (int i = 1; i < 5; ++i) p = hn::MulAdd(p, z, hn::Set(d, kC[i]));
  const V s2 = hn::Add(s, s);
  const V lm = hn::MulAdd(hn::Mul(s2, z), p, s2);
  const V kf = hn::ConvertTo(d, k);
  V r = hn::MulAdd(kf, hn::Set(d, exp_constants::kLn2Hi),
                   hn::MulAdd(kf, hn::Set(d, exp_constants::kLn2Lo), lm));
  const V inf = hn::Set(d, std::numeric_limits<float>::infinity());
  r = hn::IfThenElse(hn::Eq(x, hn::Zero(d)), hn::Neg(inf), r);
  r = hn::IfThenElse(hn::Eq(x, inf), inf, r);
  // x < 0 and NaN x: NaN (the negated comparison is true for NaN)
  return hn::IfThenElse(hn::Not(hn::Ge(x, hn::Zero(d))),
                        hn::Set(d, std::numeric_limits<float>::quiet_NaN()), r);
}

HWY_INLINE V tanh_vec(V x) {
  using namespace tanh_constants;
  const D d;
  const V a = hn::Abs(x);
  const V z = hn::Mul(a, a);
  V p = hn::Set(d, kC[0]);
  for (int i = 1; i < 8; ++i) p = hn::MulAdd(p, z, hn::Set(d, kC[i]));
  const V small = hn::MulAdd(hn::Mul(a, z), p, a);
  const V e = exp_vec(hn::Mul(hn::Set(d, 2.0f), hn::Min(a, hn::Set(d, kBig))));
  const V one = hn::Set(d, 1.0f);
  const V big = hn::Sub(one, hn::Div(hn::Set(d, 2.0f), hn::Add(e, one)));
  const V r = hn::CopySign(hn::IfThenElse(hn::Lt(a, hn::Set(d, kSmall)), small, big), x);
  return hn::IfThenElse(hn::IsNaN(x), x, r);  // Min(NaN, 9) is 9 on x86: NaN in, NaN out
}

// y[i] = f(x[i]), whole vectors then the tail as one whole vector from a padded copy.
template <class F>
HWY_INLINE void map_vec(const float* x, float* y, size_t n, F f) {
  const D d;
  const size_t L = hn::Lanes(d);
  size_t i = 0;
  for (; i + L <= n; i += L) hn::StoreU(f(hn::LoadU(d, x + i)), d, y + i);
  if (i < n) {
    HWY_ALIGN float pad[HWY_MAX_BYTES / sizeof(float)] = {};
    std::memcpy(pad, x + i, (n - i) * sizeof(float));
    hn::Store(f(hn::Load(d, pad)), d, pad);
    std::memcpy(y + i, pad, (n - i) * sizeof(float));
  }
}

void ExpF32(const float* x, float* y, size_t n) {
  map_vec(x, y, n, [](V v) HWY_ATTR { return exp_vec(v); });
}
void LogF32(const float* x, float* y, size_t n) {
  map_vec(x, y, n, [](V v) HWY_ATTR { return log_vec(v); });
}
void TanhF32(const float* x, float* y, size_t n) {
  map_vec(x, y, n, [](V v) HWY_ATTR { return tanh_vec(v); });
}
#else
void ExpF32(const float* x, float* y, size_t n) {
  for (size_t i = 0; i < n; ++i) y[i] = exp_scalar(x[i]);
}
void LogF32(const float* x, float* y, size_t n) {
  for (size_t i = 0; i < n; ++i) y[i] = log_scalar(x[i]);
}
void TanhF32(const float* x, float* y, size_t n) {
  for (size_t i = 0; i < n; ++i) y[i] = tanh_scalar(x[i]);
}
#endif

}  // namespace mf::nn::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace mf::nn::kernels {

HWY_EXPORT(ExpF32);
HWY_EXPORT(LogF32);
HWY_EXPORT(TanhF32);

void exp_f32(const float* x, float* y, size_t n) {
  HWY_DYNAMIC_DISPATCH(ExpF32)(x, y, n);
}
void log_f32(const float* x, float* y, size_t n) {
  HWY_DYNAMIC_DISPATCH(LogF32)(x, y, n);
}
void tanh_f32(const float* x, float* y, size_t n) {
  HWY_DYNAMIC_DISPATCH(TanhF32)(x, y, n);
}

// The scalar code of the best target: the same bits as every vector lane, and std::fma is one
// instruction there (the baseline's is a libm call per multiply-add).
HWY_EXPORT(exp_scalar);
HWY_EXPORT(log_scalar);
HWY_EXPORT(tanh_scalar);

float exp_one(float x) {
  return HWY_DYNAMIC_DISPATCH(exp_scalar)(x);
}
float log_one(float x) {
  return HWY_DYNAMIC_DISPATCH(log_scalar)(x);
}
float tanh_one(float x) {
  return HWY_DYNAMIC_DISPATCH(tanh_scalar)(x);
}

}  // namespace mf::nn::kernels
#endif
