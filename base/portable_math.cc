#include "base/portable_math.h"

#include <bit>
#include <cstdint>
#include <limits>

// Every result below is a fixed sequence of correctly rounded IEEE-754 double operations (+ - * /,
// comparisons, exact conversions, exact scaling by powers of two built from bits), so it has the
// same bits on every x86-64 CPU and every -march. That holds only while the compiler neither
// contracts a * b + c into an FMA nor reassociates: this file relies on the project-wide
// -ffp-contract=off -fno-fast-math (top-level CMakeLists.txt). With contraction the bits change
// and the error-free transformations below (TwoSum, Dekker's product) stop being exact (GCC's
// default contraction was measured to change the bits and the accuracy). Clang is told again
// below; a -ffast-math build is refused. Round-to-nearest (the default rounding mode) is
// assumed. No std::fma and no libm function is called.
#if defined(__FAST_MATH__)
#error "base/portable_math.cc must not be compiled with -ffast-math"
#endif
#if defined(__clang__)
#pragma clang fp contract(off)
#endif

namespace mf::pmath {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kTwo52 = 4503599627370496.0;  // 2^52

// ln 2 = kLn2Hi + kLn2Lo (+ 2.8e-31 relative). kLn2Hi is ln 2 rounded to 42 significant bits (its
// 11 low bits are zero), so k * kLn2Hi is exact for every integer |k| < 2048.
constexpr double kLn2Hi = 0x1.62e42fefa3800p-1;
constexpr double kLn2Lo = 0x1.ef35793c76730p-45;
// ln 2 / 64 = kLn64Hi + kLn64Lo: kLn64Hi has 36 significant bits, so n kLn64Hi is exact for
// |n| < 2^17 (exp's n stays below 69,000); kInvLn64 = 64 / ln 2 rounded.
constexpr double kLn64Hi = 0x1.62e42fefa0000p-7;
constexpr double kLn64Lo = 0x1.cf79abc9e3b3ap-46;
constexpr double kInvLn64 = 0x1.71547652b82fep+6;
// pi/2 = kPio2Hi + kPio2Lo (+ 1e-33 relative).
constexpr double kPio2Hi = 0x1.921fb54442d18p+0;
constexpr double kPio2Lo = 0x1.1a62633145c07p-54;
constexpr double kSqrt2 = 0x1.6a09e667f3bcdp+0;

// 2^k for an integer k in [-1022, 1023], built from the bits.
double pow2(int k) {
  return std::bit_cast<double>(static_cast<uint64_t>(k + 1023) << 52);
}

// p * 2^n with one rounding, for p in [0.5, 4] and n in [-1100, 1100]: the first product is exact
// (a normal number), only the second rounds (to a subnormal, or overflows to infinity).
double scale2(double p, int n) {
  const int n1 = n / 2;
  return (p * pow2(n1)) * pow2(n - n1);
}

// (hi + lo) * 2^n with one rounding, for hi in [0.5, 4], |lo| <= ulp(hi) / 2 and n in [-1100,
// 1100]. A result in the subnormal range is rounded once to its spacing 2^-1074 (rounding hi + lo
// first and then again to the subnormal spacing could be off by up to 0.75 of that spacing): in
// units of 2^-1074 the value is a + b, and adding 2^52 rounds it to an integer.
double scale2_pair(double hi, double lo, int n) {
  if (n <= -1020) {
    const double s = pow2(n + 1074);
    const double a = hi * s;  // exact
    if (a < kTwo52) {
      const double b = lo * s;
      const double s1 = a + kTwo52;                  // a rounded to an integer, plus 2^52
      const double a_err = a - (s1 - kTwo52);        // exactly that rounding's error
      const double k = (s1 + (a_err + b)) - kTwo52;  // round(a + b), an integer <= 2^52
      return k * 0x1p-1074;                          // exact
    }
  }
  return scale2(hi + lo, n);
}

// The nearest integer to v (ties to even), exactly, for any v: below 2^52 adding and removing
// 2^52 rounds away the fraction; from 2^52 on every double is an integer. NaN stays NaN.
double round_nearest(double v) {
  const double a = v < 0.0 ? -v : v;
  if (!(a < kTwo52)) return v;
  const double r = (a + kTwo52) - kTwo52;
  return v < 0.0 ? -r : r;
}

// Veltkamp's split: a == hi + lo exactly, hi with the upper 26 significant bits (|a| < 2^995).
void split(double a, double& hi, double& lo) {
  const double c = 134217729.0 * a;  // 2^27 + 1
  hi = c - (c - a);
  lo = a - hi;
}

// Dekker's product error: a * b == p + two_prod_err(a, b, p) exactly for p = a * b rounded (no
// FMA needed), barring overflow and underflow.
double two_prod_err(double a, double b, double p) {
  double ah, al, bh, bl;
  split(a, ah, al);
  split(b, bh, bl);
  return ((ah * bh - p) + ah * bl + al * bh) + al * bl;
}

// Knuth's TwoSum: a + b == sum + err exactly, for any finite a, b.
double two_sum(double a, double b, double& err) {
  const double sum = a + b;
  const double bv = sum - a;
  err = (a - (sum - bv)) + (b - bv);
  return sum;
}

// Horner's rule: c[0] + x (c[1] + x (c[2] + ...)).
template <int N>
double horner(double x, const double (&c)[N]) {
  double p = c[N - 1];
  for (int i = N - 2; i >= 0; --i) p = p * x + c[i];
  return p;
}

// e^r - 1 = r + r^2 (1/2 + r/6 + ... + r^4/720): the Taylor coefficients 1/k!, k = 2..6.
constexpr double kExpTaylor[] = {1.0 / 2, 1.0 / 6, 1.0 / 24, 1.0 / 120, 1.0 / 720};

// 2^(j/64), j = 0..63, as hi + lo: hi rounded to nearest, lo the rest rounded (computed with 60
// significant decimal digits; 2^-106 relative).
constexpr double kExp2Table[64][2] = {
    {0x1.0000000000000p+0, 0x0.0p+0},
    {0x1.02c9a3e778061p+0, -0x1.19083535b085dp-56},
    {0x1.059b0d3158574p+0, 0x1.d73e2a475b465p-55},
    {0x1.0874518759bc8p+0, 0x1.186be4bb284ffp-57},
    {0x1.0b5586cf9890fp+0, 0x1.8a62e4adc610bp-54},
    {0x1.0e3ec32d3d1a2p+0, 0x1.03a1727c57b53p-59},
    {0x1.11301d0125b51p+0, -0x1.6c51039449b3ap-54},
    {0x1.1429aaea92de0p+0, -0x1.32fbf9af1369ep-54},
    {0x1.172b83c7d517bp+0, -0x1.19041b9d78a76p-55},
    {0x1.1a35beb6fcb75p+0, 0x1.e5b4c7b4968e4p-55},
    {0x1.1d4873168b9aap+0, 0x1.e016e00a2643cp-54},
    {0x1.2063b88628cd6p+0, 0x1.dc775814a8495p-55},
    {0x1.2387a6e756238p+0, 0x1.9b07eb6c70573p-54},
    {0x1.26b4565e27cddp+0, 0x1.2bd339940e9d9p-55},
    {0x1.29e9df51fdee1p+0, 0x1.612e8afad1255p-55},
    {0x1.2d285a6e4030bp+0, 0x1.0024754db41d5p-54},
    {0x1.306fe0a31b715p+0, 0x1.6f46ad23182e4p-55},
    {0x1.33c08b26416ffp+0, 0x1.32721843659a6p-54},
    {0x1.371a7373aa9cbp+0, -0x1.63aeabf42eae2p-54},
    {0x1.3a7db34e59ff7p+0, -0x1.5e436d661f5e3p-56},
    {0x1.3dea64c123422p+0, 0x1.ada0911f09ebcp-55},
    {0x1.4160a21f72e2ap+0, -0x1.ef3691c309278p-58},
    {0x1.44e086061892dp+0, 0x1.89b7a04ef80d0p-59},
    {0x1.486a2b5c13cd0p+0, 0x1.3c1a3b69062f0p-56},
    {0x1.4bfdad5362a27p+0, 0x1.d4397afec42e2p-56},
    {0x1.4f9b2769d2ca7p+0, -0x1.4b309d25957e3p-54},
    {0x1.5342b569d4f82p+0, -0x1.07abe1db13cadp-55},
    {0x1.56f4736b527dap+0, 0x1.9bb2c011d93adp-54},
    {0x1.5ab07dd485429p+0, 0x1.6324c054647adp-54},
    {0x1.5e76f15ad2148p+0, 0x1.ba6f93080e65ep-54},
    {0x1.6247eb03a5585p+0, -0x1.383c17e40b497p-54},
    {0x1.6623882552225p+0, -0x1.bb60987591c34p-54},
    {0x1.6a09e667f3bcdp+0, -0x1.bdd3413b26456p-54},
    {0x1.6dfb23c651a2fp+0, -0x1.bbe3a683c88abp-57},
    {0x1.71f75e8ec5f74p+0, -0x1.16e4786887a99p-55},
    {0x1.75feb564267c9p+0, -0x1.0245957316dd3p-54},
    {0x1.7a11473eb0187p+0, -0x1.41577ee04992fp-55},
    {0x1.7e2f336cf4e62p+0, 0x1.05d02ba15797ep-56},
    {0x1.82589994cce13p+0, -0x1.d4c1dd41532d8p-54},
    {0x1.868d99b4492edp+0, -0x1.fc6f89bd4f6bap-54},
    {0x1.8ace5422aa0dbp+0, 0x1.6e9f156864b27p-54},
    {0x1.8f1ae99157736p+0, 0x1.5cc13a2e3976cp-55},
    {0x1.93737b0cdc5e5p+0, -0x1.75fc781b57ebcp-57},
    {0x1.97d829fde4e50p+0, -0x1.d185b7c1b85d1p-54},
    {0x1.9c49182a3f090p+0, 0x1.c7c46b071f2bep-56},
    {0x1.a0c667b5de565p+0, -0x1.359495d1cd533p-54},
    {0x1.a5503b23e255dp+0, -0x1.d2f6edb8d41e1p-54},
    {0x1.a9e6b5579fdbfp+0, 0x1.0fac90ef7fd31p-54},
    {0x1.ae89f995ad3adp+0, 0x1.7a1cd345dcc81p-54},
    {0x1.b33a2b84f15fbp+0, -0x1.2805e3084d708p-57},
    {0x1.b7f76f2fb5e47p+0, -0x1.5584f7e54ac3bp-56},
    {0x1.bcc1e904bc1d2p+0, 0x1.23dd07a2d9e84p-55},
    {0x1.c199bdd85529cp+0, 0x1.11065895048ddp-55},
    {0x1.c67f12e57d14bp+0, 0x1.2884dff483cadp-54},
    {0x1.cb720dcef9069p+0, 0x1.503cbd1e949dbp-56},
    {0x1.d072d4a07897cp+0, -0x1.cbc3743797a9cp-54},
    {0x1.d5818dcfba487p+0, 0x1.2ed02d75b3707p-55},
    {0x1.da9e603db3285p+0, 0x1.c2300696db532p-54},
    {0x1.dfc97337b9b5fp+0, -0x1.1a5cd4f184b5cp-54},
    {0x1.e502ee78b3ff6p+0, 0x1.39e8980a9cc8fp-55},
    {0x1.ea4afa2a490dap+0, -0x1.e9c23179c2893p-54},
    {0x1.efa1bee615a27p+0, 0x1.dc7f486a4b6b0p-54},
    {0x1.f50765b6e4540p+0, 0x1.9d3e12dd8a18bp-54},
    {0x1.fa7c1819e90d8p+0, 0x1.74853f3a5931ep-55},
};

// log(1 + f) = f - f^2/2 + f^2 (f (1/3 - f/4 + ... - f^7/10)): the coefficients (-1)^(k+1)/k,
// k = 3..10.
constexpr double kLog1pTaylor[] = {1.0 / 3, -1.0 / 4, 1.0 / 5, -1.0 / 6,
                                   1.0 / 7, -1.0 / 8, 1.0 / 9, -1.0 / 10};

// log(1 + r) - r = r^2 (-1/2 + r/3 - ... - r^6/8).
constexpr double kLogSeries[] = {-1.0 / 2, 1.0 / 3, -1.0 / 4, 1.0 / 5, -1.0 / 6, 1.0 / 7, -1.0 / 8};

// For j = 0..127: c = 1 + (j + 1/2)/128 (exact, 9 significant bits), 1/c rounded, and log c as
// hi + lo (computed with 60 significant decimal digits; 2^-106 relative).
constexpr double kLogTable[128][4] = {
    {0x1.0100000000000p+0, 0x1.fe01fe01fe020p-1, 0x1.ff00aa2b10bc0p-9, 0x1.2821ad5a6d353p-63},
    {0x1.0300000000000p+0, 0x1.fa11caa01fa12p-1, 0x1.7dc475f810a77p-7, -0x1.16d7687d3df21p-62},
    {0x1.0500000000000p+0, 0x1.f6310aca0dbb5p-1, 0x1.3cea44346a575p-6, -0x1.0cb5a902b3a1cp-62},
    {0x1.0700000000000p+0, 0x1.f25f644230ab5p-1, 0x1.b9fc027af9198p-6, -0x1.0ae69229dc868p-64},
    {0x1.0900000000000p+0, 0x1.ee9c7f8458e02p-1, 0x1.1b0d98923d980p-5, -0x1.e9ae889bac481p-60},
    {0x1.0b00000000000p+0, 0x1.eae807aba01ebp-1, 0x1.58a5bafc8e4d5p-5, -0x1.ce55c2b4e2b72p-59},
    {0x1.0d00000000000p+0, 0x1.e741aa59750e4p-1, 0x1.95c830ec8e3ebp-5, 0x1.f5a0e80520bf2p-59},
    {0x1.0f00000000000p+0, 0x1.e3a9179dc1a73p-1, 0x1.d276b8adb0b52p-5, 0x1.1e3c53257fd47p-61},
    {0x1.1100000000000p+0, 0x1.e01e01e01e01ep-1, 0x1.075983598e471p-4, 0x1.80da5333c45b8p-59},
    {0x1.1300000000000p+0, 0x1.dca01dca01dcap-1, 0x1.253f62f0a1417p-4, -0x1.c125963fc4cfdp-62},
    {0x1.1500000000000p+0, 0x1.d92f2231e7f8ap-1, 0x1.42edcbea646f0p-4, 0x1.ddd4f935996c9p-59},
    {0x1.1700000000000p+0, 0x1.d5cac807572b2p-1, 0x1.60658a93750c4p-4, -0x1.388458ec21b6ap-58},
    {0x1.1900000000000p+0, 0x1.d272ca3fc5b1ap-1, 0x1.7da766d7b12cdp-4, -0x1.eeedfcdd94131p-58},
    {0x1.1b00000000000p+0, 0x1.cf26e5c44bfc6p-1, 0x1.9ab42462033adp-4, -0x1.2099e1c184e8ep-59},
    {0x1.1d00000000000p+0, 0x1.cbe6d9601cbe7p-1, 0x1.b78c82bb0eda1p-4, 0x1.0878cf0327e21p-61},
    {0x1.1f00000000000p+0, 0x1.c8b265afb8a42p-1, 0x1.d4313d66cb35dp-4, 0x1.790dd951d90fap-58},
    {0x1.2100000000000p+0, 0x1.c5894d10d4986p-1, 0x1.f0a30c01162a6p-4, 0x1.85f325c5bbacdp-58},
    {0x1.2300000000000p+0, 0x1.c26b5392ea01cp-1, 0x1.0671512ca596ep-3, 0x1.50c647eb86499p-58},
    {0x1.2500000000000p+0, 0x1.bf583ee868d8bp-1, 0x1.14785846742acp-3, 0x1.a28813e3a7f07p-57},
    {0x1.2700000000000p+0, 0x1.bc4fd65883e7bp-1, 0x1.2266f190a5acbp-3, 0x1.f547bf1809e88p-57},
    {0x1.2900000000000p+0, 0x1.b951e2b18ff23p-1, 0x1.303d718e47fd3p-3, -0x1.6b9c7d96091fap-63},
    {0x1.2b00000000000p+0, 0x1.b65e2e3beee05p-1, 0x1.3dfc2b0ecc62ap-3, -0x1.ab3a8e7d81017p-58},
    {0x1.2d00000000000p+0, 0x1.b37484ad806cep-1, 0x1.4ba36f39a55e5p-3, 0x1.68981bcc36756p-57},
    {0x1.2f00000000000p+0, 0x1.b094b31d922a4p-1, 0x1.59338d9982086p-3, -0x1.65d22aa8ad7cfp-58},
    {0x1.3100000000000p+0, 0x1.adbe87f94905ep-1, 0x1.66acd4272ad51p-3, -0x1.0900e4e1ea8b2p-58},
    {0x1.3300000000000p+0, 0x1.aaf1d2f87ebfdp-1, 0x1.740f8f54037a5p-3, -0x1.b264062a84cdbp-58},
    {0x1.3500000000000p+0, 0x1.a82e65130e159p-1, 0x1.815c0a14357ebp-3, -0x1.4be48073a0564p-58},
    {0x1.3700000000000p+0, 0x1.a574107688a4ap-1, 0x1.8e928de886d41p-3, -0x1.569d851a56770p-57},
    {0x1.3900000000000p+0, 0x1.a2c2a87c51ca0p-1, 0x1.9bb362e7dfb83p-3, 0x1.575e31f003e0cp-57},
    {0x1.3b00000000000p+0, 0x1.a01a01a01a01ap-1, 0x1.a8becfc882f19p-3, -0x1.e8c37918c39ebp-58},
    {0x1.3d00000000000p+0, 0x1.9d79f176b682dp-1, 0x1.b5b519e8fb5a4p-3, 0x1.ba27fdc19e1a0p-57},
    {0x1.3f00000000000p+0, 0x1.9ae24ea5510dap-1, 0x1.c2968558c18c1p-3, -0x1.73dee38a3fb6bp-57},
    {0x1.4100000000000p+0, 0x1.9852f0d8ec0ffp-1, 0x1.cf6354e09c5dcp-3, 0x1.239a07d55b695p-57},
    {0x1.4300000000000p+0, 0x1.95cbb0be377aep-1, 0x1.dc1bca0abec7dp-3, 0x1.834c51998b6fcp-57},
    {0x1.4500000000000p+0, 0x1.934c67f9b2ce6p-1, 0x1.e8c0252aa5a60p-3, -0x1.6e03a39bfc89bp-59},
    {0x1.4700000000000p+0, 0x1.90d4f120190d5p-1, 0x1.f550a564b7b37p-3, 0x1.c5f6dfd018c37p-61},
    {0x1.4900000000000p+0, 0x1.8e6527af1373fp-1, 0x1.00e6c45ad501dp-2, -0x1.cb9568ff6feadp-57},
    {0x1.4b00000000000p+0, 0x1.8bfce8062ff3ap-1, 0x1.071b85fcd590dp-2, 0x1.d1707f97bde80p-58},
    {0x1.4d00000000000p+0, 0x1.899c0f601899cp-1, 0x1.0d46b579ab74bp-2, 0x1.03ec81c3cbd92p-57},
    {0x1.4f00000000000p+0, 0x1.87427bcc092b9p-1, 0x1.136870293a8b0p-2, 0x1.7b66298edd24ap-56},
    {0x1.5100000000000p+0, 0x1.84f00c2780614p-1, 0x1.1980d2dd4236fp-2, 0x1.9d3d1b0e4d147p-56},
    {0x1.5300000000000p+0, 0x1.82a4a0182a4a0p-1, 0x1.1f8ff9e48a2f3p-2, -0x1.c9fdf9a0c4b07p-56},
    {0x1.5500000000000p+0, 0x1.8060180601806p-1, 0x1.2596010df763ap-2, -0x1.0f76c57075e9ep-58},
    {0x1.5700000000000p+0, 0x1.7e225515a4f1dp-1, 0x1.2b9303ab89d25p-2, -0x1.896b5fd852ad4p-56},
    {0x1.5900000000000p+0, 0x1.7beb3922e017cp-1, 0x1.31871c9544185p-2, -0x1.51acc4c09b379p-60},
    {0x1.5b00000000000p+0, 0x1.79baa6bb6398bp-1, 0x1.3772662bfd85bp-2, -0x1.b5629d8117de7p-59},
    {0x1.5d00000000000p+0, 0x1.77908119ac60dp-1, 0x1.3d54fa5c1f710p-2, -0x1.e3265c6a1c98dp-56},
    {0x1.5f00000000000p+0, 0x1.756cac201756dp-1, 0x1.432ef2a04e814p-2, -0x1.29931715ac903p-56},
    {0x1.6100000000000p+0, 0x1.734f0c541fe8dp-1, 0x1.49006804009d1p-2, -0x1.9ffc341f177dcp-57},
    {0x1.6300000000000p+0, 0x1.713786d9c7c09p-1, 0x1.4ec973260026ap-2, -0x1.42a87d977dc5ep-56},
    {0x1.6500000000000p+0, 0x1.6f26016f26017p-1, 0x1.548a2c3add263p-2, -0x1.819cf7e308ddbp-57},
    {0x1.6700000000000p+0, 0x1.6d1a62681c861p-1, 0x1.5a42ab0f4cfe2p-2, -0x1.8ebcb7dee9a3dp-56},
    {0x1.6900000000000p+0, 0x1.6b1490aa31a3dp-1, 0x1.5ff3070a793d4p-2, -0x1.bc60efafc6f6ep-57},
    {0x1.6b00000000000p+0, 0x1.691473a88d0c0p-1, 0x1.659b57303e1f3p-2, -0x1.f893d41c411f1p-56},
    {0x1.6d00000000000p+0, 0x1.6719f3601671ap-1, 0x1.6b3bb2235943ep-2, -0x1.da856ccd987b3p-56},
    {0x1.6f00000000000p+0, 0x1.6524f853b4aa3p-1, 0x1.70d42e2789236p-2, -0x1.52cc811d78d59p-57},
    {0x1.7100000000000p+0, 0x1.63356b88ac0dep-1, 0x1.7664e1239dbcfp-2, -0x1.f6d5d64f5daf8p-57},
    {0x1.7300000000000p+0, 0x1.614b36831ae94p-1, 0x1.7bede0a37afc0p-2, -0x1.8783cb9801a5cp-56},
    {0x1.7500000000000p+0, 0x1.5f66434292dfcp-1, 0x1.816f41da0d496p-2, -0x1.2923ca04b701cp-56},
    {0x1.7700000000000p+0, 0x1.5d867c3ece2a5p-1, 0x1.86e919a330ba0p-2, 0x1.3f9b16feb7dd8p-59},
    {0x1.7900000000000p+0, 0x1.5babcc647fa91p-1, 0x1.8c5b7c858b48bp-2, -0x1.e0ab4fdfa0595p-56},
    {0x1.7b00000000000p+0, 0x1.59d61f123ccaap-1, 0x1.91c67eb45a83ep-2, -0x1.e0e0ae234ae11p-56},
    {0x1.7d00000000000p+0, 0x1.5805601580560p-1, 0x1.972a341135158p-2, 0x1.a5c09d24b70d9p-56},
    {0x1.7f00000000000p+0, 0x1.56397ba7c52e2p-1, 0x1.9c86b02dc0863p-2, -0x1.917eeb69dd421p-56},
    {0x1.8100000000000p+0, 0x1.54725e6bb82fep-1, 0x1.a1dc064d5b995p-2, 0x1.90128698ba0b8p-56},
    {0x1.8300000000000p+0, 0x1.52aff56a8054bp-1, 0x1.a72a4966bd9eap-2, 0x1.6a76b1a7d87c3p-58},
    {0x1.8500000000000p+0, 0x1.50f22e111c4c5p-1, 0x1.ac718c258b0e4p-2, 0x1.8163d6f46f714p-59},
    {0x1.8700000000000p+0, 0x1.4f38f62dd4c9bp-1, 0x1.b1b1e0ebdfc5bp-2, 0x1.a4479608a2c55p-56},
    {0x1.8900000000000p+0, 0x1.4d843bedc2c4cp-1, 0x1.b6eb59d3cf35ep-2, -0x1.8adbccd326a3cp-56},
    {0x1.8b00000000000p+0, 0x1.4bd3edda68fe1p-1, 0x1.bc1e08b0dad0ap-2, 0x1.09e8707055996p-56},
    {0x1.8d00000000000p+0, 0x1.4a27fad76014ap-1, 0x1.c149ff115f027p-2, -0x1.4cbcb90c06305p-56},
    {0x1.8f00000000000p+0, 0x1.4880522014880p-1, 0x1.c66f4e3ff6ff8p-2, -0x1.82947258b688bp-58},
    {0x1.9100000000000p+0, 0x1.46dce34596066p-1, 0x1.cb8e0744d7acap-2, -0x1.48879a214a2afp-61},
    {0x1.9300000000000p+0, 0x1.453d9e2c776cap-1, 0x1.d0a63ae721e64p-2, 0x1.2acce112c40f2p-57},
    {0x1.9500000000000p+0, 0x1.43a2730abee4dp-1, 0x1.d5b7f9ae2c684p-2, -0x1.a7be7f84ac06ap-57},
    {0x1.9700000000000p+0, 0x1.420b5265e5951p-1, 0x1.dac353e2c5954p-2, 0x1.18734b81a1bf8p-57},
    {0x1.9900000000000p+0, 0x1.40782d10e6566p-1, 0x1.dfc859906d5b5p-2, 0x1.01e1399f96398p-56},
    {0x1.9b00000000000p+0, 0x1.3ee8f42a5af07p-1, 0x1.e4c71a8687704p-2, 0x1.667923e1f5a8ep-57},
    {0x1.9d00000000000p+0, 0x1.3d5d991aa75c6p-1, 0x1.e9bfa659861f5p-2, 0x1.91bafc7dbe130p-56},
    {0x1.9f00000000000p+0, 0x1.3bd60d9232955p-1, 0x1.eeb20c640ddf4p-2, 0x1.ac371d7c8f7f5p-57},
    {0x1.a100000000000p+0, 0x1.3a524387ac822p-1, 0x1.f39e5bc811e5cp-2, -0x1.97fc777bb19e5p-57},
    {0x1.a300000000000p+0, 0x1.38d22d366088ep-1, 0x1.f884a36fe9ec2p-2, 0x1.6315c9e010800p-57},
    {0x1.a500000000000p+0, 0x1.3755bd1c945eep-1, 0x1.fd64f20f61572p-2, -0x1.adb0ac2cead1bp-57},
    {0x1.a700000000000p+0, 0x1.35dce5f9f2af8p-1, 0x1.011fab125ff8ap-1, 0x1.810dd40845ddep-57},
    {0x1.a900000000000p+0, 0x1.34679ace01346p-1, 0x1.0389eefce633bp-1, 0x1.e155c53483748p-56},
    {0x1.ab00000000000p+0, 0x1.32f5ced6a1dfap-1, 0x1.05f14bd26459cp-1, 0x1.535b8ee4f9efep-58},
    {0x1.ad00000000000p+0, 0x1.3187758e9ebb6p-1, 0x1.0855c884b450ep-1, 0x1.705826e49f318p-55},
    {0x1.af00000000000p+0, 0x1.301c82ac40260p-1, 0x1.0ab76bece14d2p-1, -0x1.fd6c935453f66p-56},
    {0x1.b100000000000p+0, 0x1.2eb4ea1fed14bp-1, 0x1.0d163ccb9d6b8p-1, -0x1.f7b9a9a8bc30fp-57},
    {0x1.b300000000000p+0, 0x1.2d50a012d50a0p-1, 0x1.0f7241c9b497dp-1, 0x1.3a8443b9db19dp-55},
    {0x1.b500000000000p+0, 0x1.2bef98e5a3711p-1, 0x1.11cb81787ccf8p-1, 0x1.02387ab1fcc90p-55},
    {0x1.b700000000000p+0, 0x1.2a91c92f3c105p-1, 0x1.1422025243d45p-1, -0x1.ad0e24adb489ep-58},
    {0x1.b900000000000p+0, 0x1.293725bb804a5p-1, 0x1.1675cababa60ep-1, 0x1.ce63eab883717p-60},
    {0x1.bb00000000000p+0, 0x1.27dfa38a1ce4dp-1, 0x1.18c6e0ff5cf06p-1, 0x1.765142c2c671fp-58},
    {0x1.bd00000000000p+0, 0x1.268b37cd60127p-1, 0x1.1b154b57da29fp-1, -0x1.011eb47db6a99p-57},
    {0x1.bf00000000000p+0, 0x1.2539d7e9177b2p-1, 0x1.1d610fe677003p-1, 0x1.09d58d91e58f2p-58},
    {0x1.c100000000000p+0, 0x1.23eb79717605bp-1, 0x1.1faa34b87094cp-1, 0x1.817b8f7a193b0p-58},
    {0x1.c300000000000p+0, 0x1.22a0122a0122ap-1, 0x1.21f0bfc65beecp-1, -0x1.e24f0c9187c92p-57},
    {0x1.c500000000000p+0, 0x1.21579804855e6p-1, 0x1.2434b6f483934p-1, -0x1.debb8cf0f6d11p-57},
    {0x1.c700000000000p+0, 0x1.2012012012012p-1, 0x1.26762013430e0p-1, -0x1.96a95781c6727p-56},
    {0x1.c900000000000p+0, 0x1.1ecf43c7fb84cp-1, 0x1.28b500df60783p-1, -0x1.43f60605aaab3p-55},
    {0x1.cb00000000000p+0, 0x1.1d8f5672e4abdp-1, 0x1.2af15f02640adp-1, 0x1.cb064524aceb0p-57},
    {0x1.cd00000000000p+0, 0x1.1c522fc1ce059p-1, 0x1.2d2b4012edc9ep-1, -0x1.51162c99b1cabp-55},
    {0x1.cf00000000000p+0, 0x1.1b17c67f2bae3p-1, 0x1.2f62a99509546p-1, 0x1.6c686739ffd99p-56},
    {0x1.d100000000000p+0, 0x1.19e0119e0119ep-1, 0x1.3197a0fa7fe6ap-1, 0x1.d6348fb97128fp-57},
    {0x1.d300000000000p+0, 0x1.18ab083902bdbp-1, 0x1.33ca2ba328995p-1, -0x1.bf28b3205ede1p-56},
    {0x1.d500000000000p+0, 0x1.1778a191bd684p-1, 0x1.35fa4edd36ea0p-1, 0x1.27d4680964362p-60},
    {0x1.d700000000000p+0, 0x1.1648d50fc3201p-1, 0x1.38280fe58797fp-1, -0x1.015bd362a6e5dp-55},
    {0x1.d900000000000p+0, 0x1.151b9a3fdd5c9p-1, 0x1.3a5373e7ebdfap-1, -0x1.cd8f775b8f76ep-55},
    {0x1.db00000000000p+0, 0x1.13f0e8d344724p-1, 0x1.3c7c7fff73206p-1, -0x1.be80db7025bedp-56},
    {0x1.dd00000000000p+0, 0x1.12c8b89edc0acp-1, 0x1.3ea33936b2f5cp-1, -0x1.f099168a1360bp-55},
    {0x1.df00000000000p+0, 0x1.11a3019a74826p-1, 0x1.40c7a4880dce9p-1, 0x1.14f22de7fc9e1p-56},
    {0x1.e100000000000p+0, 0x1.107fbbe011080p-1, 0x1.42e9c6ddf80bfp-1, 0x1.657dc7a65061dp-56},
    {0x1.e300000000000p+0, 0x1.0f5edfab325a2p-1, 0x1.4509a5133bb0ap-1, 0x1.40fe2852d7b5ap-55},
    {0x1.e500000000000p+0, 0x1.0e40655826011p-1, 0x1.472743f33aaadp-1, 0x1.8d6cf012a2948p-56},
    {0x1.e700000000000p+0, 0x1.0d24456359e3ap-1, 0x1.4942a83a2fc07p-1, 0x1.ed0c544652b5ap-55},
    {0x1.e900000000000p+0, 0x1.0c0a7868b4171p-1, 0x1.4b5bd6956e274p-1, -0x1.c87a06beea773p-55},
    {0x1.eb00000000000p+0, 0x1.0af2f722eecb5p-1, 0x1.4d72d3a39fd00p-1, 0x1.1cd4d414e008dp-55},
    {0x1.ed00000000000p+0, 0x1.09ddba6af8360p-1, 0x1.4f87a3f5026e9p-1, -0x1.e8ca8b1bcea9dp-55},
    {0x1.ef00000000000p+0, 0x1.08cabb37565e2p-1, 0x1.519a4c0ba3446p-1, 0x1.9b32128e4a77fp-55},
    {0x1.f100000000000p+0, 0x1.07b9f29b8eae2p-1, 0x1.53aad05b99b7dp-1, -0x1.55c8b052e2539p-55},
    {0x1.f300000000000p+0, 0x1.06ab59c7912fbp-1, 0x1.55b9354b40bcdp-1, 0x1.e4197a357cb37p-56},
    {0x1.f500000000000p+0, 0x1.059eea0727586p-1, 0x1.57c57f336f191p-1, -0x1.e953a3bc88192p-55},
    {0x1.f700000000000p+0, 0x1.04949cc1664c5p-1, 0x1.59cfb25fae87ep-1, -0x1.172904559c6b6p-58},
    {0x1.f900000000000p+0, 0x1.038c6b78247fcp-1, 0x1.5bd7d30e71c73p-1, 0x1.bf8da6db2b45cp-57},
    {0x1.fb00000000000p+0, 0x1.02864fc7729e9p-1, 0x1.5ddde57149923p-1, 0x1.dcfa37d75ef28p-55},
    {0x1.fd00000000000p+0, 0x1.0182436517a37p-1, 0x1.5fe1edad18919p-1, -0x1.ca8b610e18dbfp-55},
    {0x1.ff00000000000p+0, 0x1.0080402010080p-1, 0x1.61e3efda46467p-1, -0x1.a1b727edefae3p-55},
};

// log(1+f) = 2 atanh(s) = 2s + 2s^3/3 + 2s z^2 P(z) with s = f/(2+f), z = s^2 and
// P(z) = sum z^j/(2j+5), j = 0..9. For |s| <= 0.1716 (z <= 0.0295) the first term left out is
// below 2e-20 relative.
constexpr double kAtanhP[] = {
    1.0 / 5, 1.0 / 7, 1.0 / 9, 1.0 / 11, 1.0 / 13, 1.0 / 15, 1.0 / 17, 1.0 / 19, 1.0 / 21, 1.0 / 23,
};

// cos a = 1 - z/2 + z^2/24 + z^3 C(z), z = a^2, C: (-1)^k / (2k)!, k = 3..9. For |a| <= pi/4
// the first term left out, a^20/20!, is below 4e-21.
constexpr double kCosC[] = {
    -1.0 / 720,         1.0 / 40320,          -1.0 / 3628800,          1.0 / 479001600,
    -1.0 / 87178291200, 1.0 / 20922789888000, -1.0 / 6402373705728000,
};

// sin a = a - a^3/6 + a^5 S(z), z = a^2, S: (-1)^k / (2k+1)!, k = 2..8. For |a| <= pi/4 the
// first term left out, a^19/19!, is below 1.1e-19 relative.
constexpr double kSinS[] = {
    1.0 / 120,        -1.0 / 5040,          1.0 / 362880,          -1.0 / 39916800,
    1.0 / 6227020800, -1.0 / 1307674368000, 1.0 / 355687428096000,
};

// log x = hi + lo for a finite x > 0, the pair ~2^-60 (relative) from log x, |lo| << |hi|.
void log_parts(double x, double& hi, double& lo) {
  int k = 0;
  if (x < 0x1p-1022) {  // subnormal: make it normal (exactly)
    x *= 0x1p54;
    k = -54;
  }
  const uint64_t bits = std::bit_cast<uint64_t>(x);
  k += static_cast<int>(bits >> 52) - 1023;
  // x = 2^k m, m in [1, 2), then m in [sqrt(2)/2, sqrt(2)]
  double m = std::bit_cast<double>((bits & 0x000fffffffffffffULL) | 0x3ff0000000000000ULL);
  if (m > kSqrt2) {
    m *= 0.5;
    ++k;
  }
  const double f = m - 1.0;  // exact (Sterbenz)
  // s = f / (2 + f) as s + s_lo: d + d_lo == 2 + f exactly (Fast2Sum), then one Newton
  // correction from the exact residual f - s (d + d_lo).
  const double d = 2.0 + f;
  const double d_lo = f - (d - 2.0);
  const double s = f / d;
  const double p = s * d;
  const double p_err = two_prod_err(s, d, p);
  const double s_lo = (((f - p) - p_err) - s * d_lo) / d;  // f - p is exact (Sterbenz)
  // s^3/3 (up to 1% of the result) as t + t_err: s^2 = z + z_err, s^3 = c + c_err (Dekker,
  // with the 3 s^2 s_lo of s_lo), then the division by 3 with its exact residual.
  const double z = s * s;
  const double z_err = two_prod_err(s, s, z);
  const double c = s * z;
  const double c_err = two_prod_err(s, z, c) + (s * z_err + 3.0 * z * s_lo);
  const double t = c / 3.0;
  const double m3 = t * 3.0;
  const double t_err = (((c - m3) - two_prod_err(t, 3.0, m3)) + c_err) / 3.0;  // c - m3 exact
  // log x = k ln2_hi + 2s + 2t (summed exactly: k ln2_hi is exact, then two TwoSums) + the small
  // parts: k ln2_lo, 2 s_lo, 2 t_err and 2s z^2 P(z) (at most 6e-5).
  const double kd = static_cast<double>(k);
  double e1, e2;
  const double sum1 = two_sum(kd * kLn2Hi, 2.0 * s, e1);
  hi = two_sum(sum1, 2.0 * t, e2);
  const double small = 2.0 * (s_lo + (t_err + (s * z) * (z * horner(z, kAtanhP))));
  lo = (e1 + e2) + (kd * kLn2Lo + small);
}

// cos(a_hi + a_lo) for |a_hi| <= pi/4, |a_lo| <= ulp(a_hi).
double cos_kernel(double a_hi, double a_lo) {
  // cos a = 1 - a^2/2 + a^4/24 - a^6 C(z): the first three terms are summed exactly (a^2 and
  // a^4/24 carried as value + error, Fast2Sum and TwoSum); a^6 C(z) (at most 3.3e-4) and the
  // error terms are added before the one final rounding.
  const double z = a_hi * a_hi;
  // a^2 = z + z_err (to ~2^-106; cos(a_hi + a_lo) enters through 2 a_hi a_lo, a_lo^2 dropped)
  const double z_err = two_prod_err(a_hi, a_hi, z) + 2.0 * a_hi * a_lo;
  const double h = 0.5 * z;  // exact
  const double w = 1.0 - h;  // 1 - h == w + w_err exactly (Fast2Sum, h < 1)
  const double w_err = (1.0 - w) - h;
  const double zz = z * z;  // a^4 = zz + zz_err
  const double zz_err = two_prod_err(z, z, zz) + 2.0 * z * z_err;
  const double t = zz / 24.0;  // a^4/24 = t + t_err
  const double m = t * 24.0;
  const double t_err = (((zz - m) - two_prod_err(t, 24.0, m)) + zz_err) / 24.0;  // zz - m exact
  const double s = w + t;
  const double sv = s - w;
  const double s_err = (w - (s - sv)) + (t - sv);
  const double small = ((zz * z) * horner(z, kCosC) + t_err) - 0.5 * z_err;
  return s + ((w_err + s_err) + small);
}

// sin(a_hi + a_lo) for |a_hi| <= pi/4, |a_lo| <= ulp(a_hi).
double sin_kernel(double a_hi, double a_lo) {
  // sin a = a - a^3/6 + a^5 S(z): a^3/6 is up to a tenth of the result, so it is carried as
  // t + t_err (~2^-100 relative) and subtracted from a_hi exactly (Fast2Sum); a^5 S(z) (at most
  // 0.0025) and the a_lo terms are plain.
  const double z = a_hi * a_hi;
  const double z_err = two_prod_err(a_hi, a_hi, z);
  const double c = a_hi * z;  // a^3 = c + c_err
  const double c_err = two_prod_err(a_hi, z, c) + a_hi * z_err;
  const double t = c / 6.0;  // a^3/6 = t + t_err
  const double m = t * 6.0;
  const double t_err = (((c - m) - two_prod_err(t, 6.0, m)) + c_err) / 6.0;  // c - m is exact
  const double s = a_hi - t;
  const double s_err = (a_hi - s) - t;
  // sin(a_hi + a_lo) = sin a_hi + a_lo cos a_hi (+ a_lo^2 terms far below an ulp), with
  // cos a_hi = 1 - z/2 + z^2/24 (the a_lo a^6/720 left out is below 1e-3 ulp)
  const double small =
      a_lo * (1.0 - z * (0.5 - z * (1.0 / 24))) + ((a_hi * z) * z) * horner(z, kSinS);
  return s + (s_err + (small - t_err));
}

// (hi + lo) * 2^e, hi in [1, 2): the running value of pow_int's binary exponentiation, carried
// to 2^-103 relative per product; the exponent is separate so nothing overflows or underflows on
// the way.
struct Scaled {
  double hi;
  double lo;
  int64_t e;
};

// Once |e| passes this the final result is certainly inf or 0; saturating keeps e bounded
// without changing that (all factors are on the same side of 1).
constexpr int64_t kExpCap = int64_t{1} << 20;

Scaled mul(const Scaled& a, const Scaled& b) {
  const double p = a.hi * b.hi;  // in [1, 4)
  const double err = two_prod_err(a.hi, b.hi, p) + (a.hi * b.lo + a.lo * b.hi);
  Scaled r;
  r.hi = p + err;  // Fast2Sum: r.hi + r.lo == p + err exactly
  r.lo = err - (r.hi - p);
  r.e = a.e + b.e;
  if (r.hi >= 2.0) {
    r.hi *= 0.5;
    r.lo *= 0.5;
    ++r.e;
  } else if (r.hi < 1.0) {
    r.hi *= 2.0;
    r.lo *= 2.0;
    --r.e;
  }
  if (r.e > kExpCap) r.e = kExpCap;
  if (r.e < -kExpCap) r.e = -kExpCap;
  return r;
}

}  // namespace

double exp(double x) {
  if (x != x) return x + x;     // NaN
  if (x > 709.79) return kInf;  // e^709.79 > DBL_MAX (overflow from 709.782712893384)
  if (x < -745.2) return 0.0;   // e^-745.2 < 2^-1075 (rounds to 0 from -745.1332191019412)
  // x = n ln2/64 + r: n = nearest integer to 64 x / ln 2 (adding 1.5 * 2^52 rounds to an
  // integer), r = (x - n kLn64Hi) - n kLn64Lo, the first subtraction exact (n kLn64Hi is exact,
  // Sterbenz), |r| <= 0.0055.
  const double shifter = 0x1.8p52;
  const double nd = (x * kInvLn64 + shifter) - shifter;
  const int n = static_cast<int>(nd);
  const double r = (x - nd * kLn64Hi) - nd * kLn64Lo;
  // e^x = 2^(n >> 6) 2^(j/64) e^r, j = n & 63: 2^(j/64) from the table as hi + lo, e^r - 1 by
  // its Taylor series to r^6 (the first term left out, r^7/7!, is below 3e-21).
  const double q = r + (r * r) * horner(r, kExpTaylor);
  const int j = n & 63, k = n >> 6;
  const double hi = kExp2Table[j][0];
  const double lo = hi * q + kExp2Table[j][1];              // below 0.0056 hi
  if (k >= -1021 && k <= 1022) return (hi + lo) * pow2(k);  // one rounding, exact scaling
  const double v = hi + lo;  // subnormal or overflowing results: v + v_lo == hi + lo exactly
  const double v_lo = lo - (v - hi);
  return scale2_pair(v, v_lo, k);
}

double log(double x) {
  if (!(x > 0.0)) {
    if (x == 0.0) return -kInf;
    return x != x ? x + x : kNaN;  // NaN stays NaN; x < 0 gives NaN
  }
  if (x == kInf) return x;
  // Near 1 (|x - 1| < 2^-6), where the table's terms would cancel: the series of log(1 + f) on
  // f = x - 1 (exact), to f^10 (the first term left out is below 1e-21 absolute).
  if (x > 1.0 - 0x1p-6 && x < 1.0 + 0x1p-6) {
    const double f = x - 1.0;
    const double ff = f * f;
    return f + (ff * (f * horner(f, kLog1pTaylor)) - 0.5 * ff);
  }
  int k = 0;
  if (x < 0x1p-1022) {  // subnormal: make it normal (exactly)
    x *= 0x1p54;
    k = -54;
  }
  // x = 2^k m, m in [1, 2); c = 1 + (j + 1/2)/128 the centre of m's 128th (j: the top 7 bits of
  // the fraction), so m = c (1 + r) with |r| < 1/257 and log x = k ln 2 + log c + log(1 + r).
  const uint64_t bits = std::bit_cast<uint64_t>(x);
  k += static_cast<int>(bits >> 52) - 1023;
  const double m = std::bit_cast<double>((bits & 0x000fffffffffffffULL) | 0x3ff0000000000000ULL);
  const double* t = kLogTable[(bits >> 45) & 127];  // c, 1/c rounded, log c as hi + lo
  // r = rh + rl: rh is (m - c)/c on the grid of 2^-52, so that rh c (9-bit c) is exact and the
  // rest d - rh c is exact too; rl is that rest divided by c (to 2^-105 of r).
  const double d = m - t[0];  // exact (Sterbenz)
  const double rh = ((d * t[1]) + 1.5) - 1.5;
  const double rl = (d - rh * t[0]) * t[1];
  const double r = rh + rl;
  // log(1 + r) - r = -r^2/2 + r^3/3 - ... - r^8/8 (the first term left out is below 1e-23).
  const double poly = (r * r) * horner(r, kLogSeries);
  // k ln2_hi (exact), log c's hi and rh summed exactly (two TwoSums), the small parts after.
  const double kd = static_cast<double>(k);
  double e1, e2;
  const double s1 = two_sum(kd * kLn2Hi, t[2], e1);
  const double s2 = two_sum(s1, rh, e2);
  return s2 + ((e1 + e2) + ((kd * kLn2Lo + t[3]) + (rl + poly)));
}

double log1p(double x) {
  if (!(x > -1.0)) {
    if (x == -1.0) return -kInf;
    return x != x ? x + x : kNaN;
  }
  if (x == kInf) return x;
  const double u = 1.0 + x;
  // |x| <= 2^-53: log1p x = x - x^2/2 + ..., x^2/2 below half an ulp of x.
  if (u == 1.0) return x - 0.5 * x * x;
  // 1 + x == u + e exactly (Fast2Sum, the larger operand first), |e| <= 2^-53 u, and
  // log(1 + x) = log u + log(1 + q) = log u + q - q^2/2 (+ below 2^-160), q = e/u.
  const double e = x > 1.0 ? 1.0 - (u - x) : x - (u - 1.0);
  const double q = e / u;
  double hi, lo;
  log_parts(u, hi, lo);
  // From x = 1/2 on the result is above 0.4 and q below 2^-53: q's rounding is far below an ulp.
  if (!(x < 0.5)) return hi + (lo + q);
  // For small |x|, q can be a quarter of the result: it is added exactly (TwoSum), with the
  // exact residual of its division.
  const double m = q * u;
  const double q_err = ((e - m) - two_prod_err(q, u, m)) / u;  // e - m is exact (Sterbenz)
  double sum_err;
  const double sum = two_sum(hi, q, sum_err);
  return sum + (sum_err + (lo + (q_err - 0.5 * q * q)));
}

double cos_2pi(double u) {
  if (u - u != 0.0) return kNaN;  // inf or NaN
  // The angle 2 pi u in turns: t = u - round(u), |t| <= 1/2, exactly; then quarter turns:
  // 4t = q + w with q in {-2, ..., 2}, |w| <= 1/2, exactly; the angle is q pi/2 + a, a = w pi/2.
  const double t = u - round_nearest(u);
  const double t4 = 4.0 * t;
  const double q = round_nearest(t4);
  const double w = t4 - q;
  // a = w (kPio2Hi + kPio2Lo) as a_hi + a_lo, |a_hi| <= pi/4.
  const double p = w * kPio2Hi;
  const double lo = two_prod_err(w, kPio2Hi, p) + w * kPio2Lo;
  const double a_hi = p + lo;
  const double a_lo = lo - (a_hi - p);
  if (q == 0.0) return cos_kernel(a_hi, a_lo);
  if (q == 1.0) return 0.0 - sin_kernel(a_hi, a_lo);  // cos(pi/2 + a) = -sin a; +0 at a = 0
  if (q == -1.0) return sin_kernel(a_hi, a_lo);       // cos(-pi/2 + a) = sin a
  return -cos_kernel(a_hi, a_lo);                     // q = +-2: cos(pi + a) = -cos a
}

double pow_int(double base, uint64_t n) {
  if (n == 0) return 1.0;
  if (base != base) return base + base;
  const uint64_t base_bits = std::bit_cast<uint64_t>(base);
  const bool negative = (base_bits >> 63) != 0 && (n & 1) != 0;        // -0.0 included
  double a = std::bit_cast<double>(base_bits & ~(uint64_t{1} << 63));  // |base|
  if (a == 0.0 || a == kInf) return negative ? -a : a;
  // a = m 2^e, m in [1, 2)
  int64_t e = 0;
  if (a < 0x1p-1022) {
    a *= 0x1p54;
    e = -54;
  }
  const uint64_t bits = std::bit_cast<uint64_t>(a);
  e += static_cast<int64_t>(bits >> 52) - 1023;
  Scaled b{std::bit_cast<double>((bits & 0x000fffffffffffffULL) | 0x3ff0000000000000ULL), 0.0, e};
  Scaled acc{1.0, 0.0, 0};
  // binary exponentiation: acc = a^(bits of n seen so far), b = a^(2^i)
  for (;;) {
    if ((n & 1) != 0) acc = mul(acc, b);
    n >>= 1;
    if (n == 0) break;
    b = mul(b, b);
  }
  double r;
  if (acc.e > 1024) {
    r = kInf;
  } else if (acc.e < -1080) {
    r = 0.0;
  } else {
    r = scale2_pair(acc.hi, acc.lo, static_cast<int>(acc.e));
  }
  return negative ? -r : r;
}

}  // namespace mf::pmath
