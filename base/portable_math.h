// Elementary functions with the same bits on every x86-64 CPU and every build (-march=x86-64-v2
// or -march=native with FMA/AVX-512, GCC or Clang, -O0 or -O3). glibc's exp/log/pow/sin/cos are
// not correctly rounded and pick FMA or non-FMA code by CPU at load time (ifunc), so their last
// bit differs between machines; a seeded run that draws Gaussians (Box-Muller) or evaluates a
// schedule through them is then not reproducible across machines.
//
// These use only correctly rounded IEEE double operations (+ - * /, comparisons, exact
// conversions and power-of-two scaling; error-free transformations such as TwoSum and Dekker's
// product carry the few leading terms in double-double), no FMA and no libm call, and rely on
// the project-wide -ffp-contract=off -fno-fast-math and on the default rounding mode (to
// nearest). They are not correctly rounded, but within a hair of it and deterministic. The error
// bounds below are the maxima measured against long double references (__float128 for pow_int,
// worst cases confirmed with mpmath) over the ~200k inputs per function of
// tests/base/portable_math_test.cc (which asserts them and pins a checksum of the output bits)
// and over 30-50M random inputs per function (log-uniform magnitudes, both signs, edges).
#pragma once

#include <cstdint>

namespace mf::pmath {

// e^x for any x, by a 64-entry table of 2^(j/64) and a degree-6 polynomial (about as fast as
// glibc's). Max error 0.515 ulp (subnormal results rounded once, to their own spacing).
// x > 709.79 -> +inf (overflow from 709.7827), x < -745.2 -> +0 (results round to 0 below
// -745.1332), exp(+-0) = 1 exactly, exp(-inf) = +0, exp(+inf) = +inf, NaN -> NaN.
double exp(double x);

// Natural logarithm, x >= 0 (subnormals included), by a 128-entry table of log c and a
// degree-8 series (a direct series within 2^-6 of 1). Max error 0.508 ulp. log(1) = +0 exactly,
// log(+-0) = -inf, log(+inf) = +inf, x < 0 or NaN -> NaN.
double log(double x);

// log(1 + x), x >= -1, accurate for tiny x (x - x^2/2 when 1 + x rounds to 1, so
// log1p(1e-300) == 1e-300). Max error 0.501 ulp. log1p(+-0) = +-0, log1p(-1) = -inf,
// log1p(+inf) = +inf, x < -1 or NaN -> NaN.
double log1p(double x);

// cos(2 pi u) for any finite u; the reduction to an eighth of a turn is exact, so large u is as
// accurate as small. Max error 0.512 ulp. cos_2pi(0) = 1 and cos_2pi(0.5) = -1 exactly (and at
// every integer and half-integer); cos_2pi(k/4) for odd k is exactly +0.0; even bit for bit
// (cos_2pi(-u) == cos_2pi(u)). +-inf or NaN -> NaN.
double cos_2pi(double u);

// base^n by binary exponentiation, carried in double-double with a separate exponent (so no
// intermediate overflow or underflow) and rounded once at the end: error <= 0.5 + (n + 64) 2^-50
// ulp (each double-double product is within 2^-103), i.e. < 0.501 ulp for n < 2^40; max
// measured 0.500 ulp (n up to 10^7 with base in (0.9, 1.1), any base with n <= 64). Plain double
// squaring would not give a log2(n)-ulp bound: each squaring doubles the relative error, so the
// error grows like n/3 ulp (3.5 million ulp measured at n ~ 10^7). pow_int(b, 0) = 1 for every
// b, NaN included; otherwise NaN -> NaN; signs, zeros and infinities as std::pow with an integer
// exponent (pow_int(-0.0, 3) = -0.0, pow_int(-inf, 2) = +inf); overflow -> +-inf, underflow -> +-0.
double pow_int(double base, uint64_t n);

}  // namespace mf::pmath
