#include "base/portable_math.h"

#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <vector>

namespace mf::pmath {
namespace {

__extension__ typedef __float128 f128;

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kDblMax = std::numeric_limits<double>::max();
constexpr double kMinSub = std::numeric_limits<double>::denorm_min();
constexpr long double kPiL = 3.141592653589793238462643383279502884L;

uint64_t bits_of(double x) {
  return std::bit_cast<uint64_t>(x);
}
double from_bits(uint64_t b) {
  return std::bit_cast<double>(b);
}

// Deterministic inputs: SplitMix64 and exact conversions only.
struct Rng {
  uint64_t s;
  uint64_t next() {
    uint64_t z = (s += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  double unit() { return static_cast<double>(next() >> 11) * 0x1p-53; }  // [0, 1)
  double uniform(double lo, double hi) { return lo + (hi - lo) * unit(); }
  // Uniform over the bit patterns of the positive doubles in [lo, hi]: log-uniform magnitudes.
  double log_uniform(double lo, double hi) {
    const uint64_t a = bits_of(lo), b = bits_of(hi);
    return from_bits(a + next() % (b - a + 1));
  }
  // Either sign, then log_uniform (two draws in a fixed order: the operands of one expression
  // are evaluated in an unspecified order, GCC and Clang differ).
  double signed_log_uniform(double lo, double hi) {
    const double sign = (next() & 1) != 0 ? 1.0 : -1.0;
    return sign * log_uniform(lo, hi);
  }
};

// The spacing of doubles at the exact value v: the ulp unit of the error.
long double ulp_at(long double v) {
  v = std::fabs(v);
  if (v < 0x1p-1022L) return 0x1p-1074L;
  return std::ldexp(1.0L, std::ilogb(v) - 52);
}

// |got - want| in ulps of want; an infinity where want does not round to one (or the reverse) is
// an infinite error.
long double ulp_error(double got, long double want) {
  const double want_d = static_cast<double>(want);
  if (std::isinf(want_d) || std::isinf(got))
    return got == want_d ? 0.0L : std::numeric_limits<long double>::infinity();
  return std::fabs(static_cast<long double>(got) - want) / ulp_at(want);
}

long double ulp_error(double got, f128 want) {
  const double want_d = static_cast<double>(want);
  if (std::isinf(want_d) || std::isinf(got))
    return got == want_d ? 0.0L : std::numeric_limits<long double>::infinity();
  const f128 diff = static_cast<f128>(got) - want;
  const long double d = static_cast<long double>(diff < 0 ? -diff : diff);
  return d / ulp_at(static_cast<long double>(want));
}

struct MaxError {
  long double ulp = 0;
  double at = 0;
  size_t count = 0;
  void add(long double e, double x) {
    ++count;
    if (!(e <= ulp)) {  // NaN errors are recorded too
      ulp = e;
      at = x;
    }
  }
};

// The reference of each function: the exact input in long double (64-bit significand, so the
// reference is within ~2^-11 ulp of the true value at double precision).
long double ref_exp(double x) {
  return std::exp(static_cast<long double>(x));
}
long double ref_log(double x) {
  return std::log(static_cast<long double>(x));
}
long double ref_log1p(double x) {
  return std::log1p(static_cast<long double>(x));
}
// cos(2 pi u) with the exact reduction to t = u - round(u) in [-1/2, 1/2] and by symmetry to
// [0, 1/2]; then cos near 0, sin of the distance to 1/4 around 1/4, -cos of the distance to 1/2
// near 1/2 (all differences exact), so that the reference stays relatively accurate near the
// zeros, where cosl(2 pi_l u) itself would not be.
long double ref_cos_2pi(double u) {
  double t = u - std::nearbyint(u);
  if (t < 0) t = -t;
  const long double two_pi = 2 * kPiL;
  if (t <= 0.125) return std::cos(two_pi * static_cast<long double>(t));
  if (t <= 0.375) return std::sin(two_pi * static_cast<long double>(0.25 - t));
  return -std::cos(two_pi * static_cast<long double>(0.5 - t));
}
// base^n by squaring in __float128 (113-bit significand): relative error ~n 2^-113.
f128 ref_pow_int(double base, uint64_t n) {
  f128 acc = 1, b = base;
  while (n != 0) {
    if ((n & 1) != 0) acc *= b;
    n >>= 1;
    if (n != 0) b *= b;
  }
  return acc;
}

template <typename Fn, typename Ref>
MaxError measure(const std::vector<double>& xs, Fn fn, Ref ref) {
  MaxError m;
  for (double x : xs) m.add(ulp_error(fn(x), ref(x)), x);
  return m;
}

void report(const char* name, const MaxError& m) {
  std::printf("[ pmath    ] %-8s max %.4Lf ulp at %.17g over %zu inputs\n", name, m.ulp, m.at,
              m.count);
}

// The ulp bounds asserted below: the maxima measured over these inputs (exp 0.5083, log 0.5020,
// log1p 0.5000, cos_2pi 0.5049, pow_int 0.5000) and over 30-50M random inputs per function (0.515,
// 0.508, 0.501, 0.512, 0.500; see base/portable_math.h), plus a small margin.
constexpr long double kExpBound = 0.52L;
constexpr long double kLogBound = 0.52L;
constexpr long double kLog1pBound = 0.51L;
constexpr long double kCos2piBound = 0.52L;
constexpr long double kPowIntBound = 0.51L;

std::vector<double> exp_inputs() {
  Rng rng{1};
  std::vector<double> xs;
  for (int i = 0; i < 80000; ++i) xs.push_back(rng.uniform(-745.2, 709.79));
  for (int i = 0; i < 80000; ++i) {
    const double x = rng.signed_log_uniform(kMinSub, 746.0);
    if (x >= -745.2 && x <= 709.79) xs.push_back(x);
  }
  // Edges: overflow, the subnormal range and the underflow to 0, each with consecutive doubles.
  for (double edge : {709.782712893384, 709.78, 709.79, -708.3964185322641, -708.4, -744.44007,
                      -745.1332191019411, -745.13321910194122, -745.2}) {
    double x = edge;
    for (int i = 0; i < 300; ++i) x = std::nextafter(x, kInf);
    for (int i = 0; i < 600; ++i) {
      if (x >= -745.2 && x <= 709.79) xs.push_back(x);
      x = std::nextafter(x, -kInf);
    }
    for (int i = 0; i < 400; ++i) xs.push_back(edge + rng.uniform(-0.05, 0.05));
  }
  // The boundaries of the reduction, (j + 1/2) ln 2, and exact integers.
  for (int j = -1075; j <= 1023; ++j) {
    const double b = (j + 0.5) * 0.6931471805599453;
    for (int k = -4; k <= 4; ++k) {
      const double x = b + k * std::ldexp(std::fabs(b) > 0 ? std::fabs(b) : 1.0, -50);
      if (x >= -745.2 && x <= 709.79) xs.push_back(x);
    }
  }
  for (int j = -745; j <= 709; ++j) xs.push_back(j);
  // Near 0.
  for (int i = 0; i < 5000; ++i) xs.push_back(rng.signed_log_uniform(kMinSub, 1e-5));
  return xs;
}

std::vector<double> log_inputs() {
  Rng rng{2};
  std::vector<double> xs;
  for (int i = 0; i < 100000; ++i) xs.push_back(rng.log_uniform(kMinSub, kDblMax));
  for (int i = 0; i < 40000; ++i) xs.push_back(1.0 + rng.signed_log_uniform(0x1p-60, 0.5));
  for (int i = 0; i < 30000; ++i) xs.push_back(rng.uniform(0.5, 2.0));
  // Consecutive doubles around 1 and around the m = sqrt(2) switch, at several binades.
  for (double c : {1.0, 1.4142135623730951, 0.70710678118654757}) {
    for (int e : {-1074, -1060, -1022, -600, -1, 0, 1, 600, 1023}) {
      double x = std::ldexp(c, e);
      if (x == 0 || std::isinf(x)) continue;
      for (int i = 0; i < 500; ++i) x = std::nextafter(x, 0.0);
      for (int i = 0; i < 1000; ++i) {
        xs.push_back(x);
        x = std::nextafter(x, kInf);
      }
    }
  }
  for (int e = -1074; e <= 1023; ++e) xs.push_back(std::ldexp(1.0, e));
  xs.push_back(kDblMax);
  return xs;
}

std::vector<double> log1p_inputs() {
  Rng rng{3};
  std::vector<double> xs;
  for (int i = 0; i < 70000; ++i) xs.push_back(rng.log_uniform(kMinSub, kDblMax));
  for (int i = 0; i < 70000; ++i) xs.push_back(-rng.log_uniform(kMinSub, 1.0 - 0x1p-53));
  for (int i = 0; i < 20000; ++i) xs.push_back(-1.0 + rng.log_uniform(0x1p-53, 0.5));
  for (int i = 0; i < 33000; ++i) xs.push_back(rng.uniform(-1.0, 4.0));
  // Around |x| = 2^-53 and 2^-52 (where 1 + x starts to differ from 1) and 1e-300.
  for (double c : {0x1p-54, 0x1p-53, 0x1p-52, 0x1p-51, 1e-300, 1e-16}) {
    for (double s : {1.0, -1.0}) {
      double x = s * c;
      for (int i = 0; i < 300; ++i) x = std::nextafter(x, 0.0);
      for (int i = 0; i < 600; ++i) {
        xs.push_back(x);
        x = std::nextafter(x, s * kInf);
      }
    }
  }
  return xs;
}

std::vector<double> cos_2pi_inputs() {
  Rng rng{4};
  std::vector<double> xs;
  for (int i = 0; i < 100000; ++i) xs.push_back(rng.unit());
  for (int i = 0; i < 40000; ++i) xs.push_back(rng.signed_log_uniform(kMinSub, 0x1p30));
  for (int i = 0; i < 20000; ++i) xs.push_back(rng.uniform(-1e6, 1e6));
  // Quadrant (k/4) and octant (k/8, where the kernel switches) boundaries: consecutive doubles
  // and small random offsets, also shifted by whole turns.
  for (int k = -8; k <= 8; ++k) {
    for (double turn : {0.0, 1.0, -3.0, 12345.0}) {
      const double c = turn + k / 8.0;
      double x = c;
      for (int i = 0; i < 200; ++i) x = std::nextafter(x, -kInf);
      for (int i = 0; i < 400; ++i) {
        xs.push_back(x);
        x = std::nextafter(x, kInf);
      }
      for (int i = 0; i < 200; ++i) xs.push_back(c + rng.signed_log_uniform(0x1p-60, 1e-3));
    }
  }
  return xs;
}

struct PowCase {
  double base;
  uint64_t n;
};

std::vector<PowCase> pow_int_inputs() {
  Rng rng{5};
  std::vector<PowCase> cs;
  // n up to 10^7, base in (0.9, 1) (mostly results in the normal range: 1 - base at most about
  // 745 / n; some underflow to subnormals and 0).
  for (int i = 0; i < 100000; ++i) {
    const uint64_t n = static_cast<uint64_t>(rng.log_uniform(1.0, 1e7));
    const double dmax = std::fmin(0.0999, 760.0 / static_cast<double>(n));
    cs.push_back({1.0 - rng.log_uniform(0x1p-53, dmax), n});
  }
  // The same above 1 (overflow near the top).
  for (int i = 0; i < 40000; ++i) {
    const uint64_t n = static_cast<uint64_t>(rng.log_uniform(1.0, 1e7));
    const double dmax = std::fmin(0.1, 720.0 / static_cast<double>(n));
    cs.push_back({1.0 + rng.log_uniform(0x1p-52, dmax), n});
  }
  // Any base, small n, both signs.
  for (int i = 0; i < 60000; ++i)
    cs.push_back({rng.signed_log_uniform(kMinSub, kDblMax), 1 + rng.next() % 64});
  return cs;
}

TEST(PortableMath, ExpAccuracy) {
  const MaxError m = measure(
      exp_inputs(), [](double x) { return exp(x); }, ref_exp);
  report("exp", m);
  EXPECT_GE(m.count, 190000u);
  EXPECT_LE(m.ulp, kExpBound) << "at x = " << m.at;
}

TEST(PortableMath, LogAccuracy) {
  const MaxError m = measure(
      log_inputs(), [](double x) { return log(x); }, ref_log);
  report("log", m);
  EXPECT_GE(m.count, 190000u);
  EXPECT_LE(m.ulp, kLogBound) << "at x = " << m.at;
}

TEST(PortableMath, Log1pAccuracy) {
  const MaxError m = measure(
      log1p_inputs(), [](double x) { return log1p(x); }, ref_log1p);
  report("log1p", m);
  EXPECT_GE(m.count, 190000u);
  EXPECT_LE(m.ulp, kLog1pBound) << "at x = " << m.at;
}

TEST(PortableMath, Cos2piAccuracy) {
  const MaxError m = measure(
      cos_2pi_inputs(), [](double u) { return cos_2pi(u); }, ref_cos_2pi);
  report("cos_2pi", m);
  EXPECT_GE(m.count, 190000u);
  EXPECT_LE(m.ulp, kCos2piBound) << "at u = " << m.at;
}

TEST(PortableMath, PowIntAccuracy) {
  MaxError m;
  uint64_t worst_n = 0;
  for (const PowCase& c : pow_int_inputs()) {
    const long double e = ulp_error(pow_int(c.base, c.n), ref_pow_int(c.base, c.n));
    const long double before = m.ulp;
    m.add(e, c.base);
    if (m.ulp != before) worst_n = c.n;
  }
  report("pow_int", m);
  EXPECT_GE(m.count, 190000u);
  EXPECT_LE(m.ulp, kPowIntBound) << "at base = " << m.at << ", n = " << worst_n;
}

TEST(PortableMath, SpecialValues) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(exp(0.0), 1.0);
  EXPECT_EQ(exp(-0.0), 1.0);
  EXPECT_EQ(exp(kInf), kInf);
  EXPECT_EQ(exp(710.0), kInf);
  EXPECT_EQ(exp(kDblMax), kInf);
  EXPECT_EQ(bits_of(exp(-kInf)), bits_of(0.0));
  EXPECT_EQ(bits_of(exp(-746.0)), bits_of(0.0));
  EXPECT_EQ(bits_of(exp(-kDblMax)), bits_of(0.0));
  EXPECT_EQ(exp(-745.0), kMinSub);  // e^-745 = 4.94e-324, within half a spacing of 2^-1074
  EXPECT_LT(exp(709.78), kInf);
  EXPECT_TRUE(std::isnan(exp(nan)));

  EXPECT_EQ(bits_of(log(1.0)), bits_of(0.0));
  EXPECT_EQ(log(0.0), -kInf);
  EXPECT_EQ(log(-0.0), -kInf);
  EXPECT_EQ(log(kInf), kInf);
  EXPECT_TRUE(std::isnan(log(-1.0)));
  EXPECT_TRUE(std::isnan(log(-kMinSub)));
  EXPECT_TRUE(std::isnan(log(-kInf)));
  EXPECT_TRUE(std::isnan(log(nan)));
  EXPECT_EQ(log(2.0), 0.6931471805599453);
  EXPECT_DOUBLE_EQ(log(kMinSub), -744.44007192138126);
  EXPECT_DOUBLE_EQ(log(kDblMax), 709.78271289338397);

  EXPECT_EQ(bits_of(log1p(0.0)), bits_of(0.0));
  EXPECT_EQ(bits_of(log1p(-0.0)), bits_of(-0.0));
  EXPECT_EQ(log1p(1e-300), 1e-300);
  EXPECT_EQ(log1p(-1e-300), -1e-300);
  EXPECT_EQ(log1p(kMinSub), kMinSub);
  EXPECT_EQ(log1p(-1.0), -kInf);
  EXPECT_EQ(log1p(kInf), kInf);
  EXPECT_TRUE(std::isnan(log1p(-1.5)));
  EXPECT_TRUE(std::isnan(log1p(-kInf)));
  EXPECT_TRUE(std::isnan(log1p(nan)));

  EXPECT_EQ(cos_2pi(0.0), 1.0);
  EXPECT_EQ(cos_2pi(-0.0), 1.0);
  EXPECT_EQ(cos_2pi(1.0), 1.0);
  EXPECT_EQ(cos_2pi(-7.0), 1.0);
  EXPECT_EQ(cos_2pi(0x1p60), 1.0);
  EXPECT_EQ(cos_2pi(0.5), -1.0);
  EXPECT_EQ(cos_2pi(-0.5), -1.0);
  EXPECT_EQ(cos_2pi(2.5), -1.0);
  EXPECT_EQ(cos_2pi(0x1p51 + 0.5), -1.0);
  for (double q : {0.25, 0.75, -0.25, -0.75, 3.25, 1e6 + 0.75})
    EXPECT_EQ(bits_of(cos_2pi(q)), bits_of(0.0)) << "cos_2pi(" << q << ")";  // exactly +0.0
  EXPECT_TRUE(std::isnan(cos_2pi(kInf)));
  EXPECT_TRUE(std::isnan(cos_2pi(-kInf)));
  EXPECT_TRUE(std::isnan(cos_2pi(nan)));

  EXPECT_EQ(pow_int(0.5, 0), 1.0);
  EXPECT_EQ(pow_int(nan, 0), 1.0);
  EXPECT_EQ(pow_int(0.0, 0), 1.0);
  EXPECT_EQ(pow_int(3.0, 1), 3.0);
  EXPECT_EQ(pow_int(3.0, 5), 243.0);
  EXPECT_EQ(pow_int(-2.0, 3), -8.0);
  EXPECT_EQ(pow_int(-2.0, 4), 16.0);
  EXPECT_EQ(pow_int(2.0, 1023), 0x1p1023);
  EXPECT_EQ(pow_int(2.0, 1024), kInf);
  EXPECT_EQ(pow_int(-2.0, 1025), -kInf);
  EXPECT_EQ(pow_int(0.5, 1074), kMinSub);
  EXPECT_EQ(bits_of(pow_int(0.5, 1075)), bits_of(0.0));  // 2^-1075 ties to even: 0
  EXPECT_EQ(bits_of(pow_int(-0.5, 1077)), bits_of(-0.0));
  EXPECT_EQ(pow_int(kMinSub, 1), kMinSub);
  EXPECT_EQ(bits_of(pow_int(kMinSub, 2)), bits_of(0.0));
  EXPECT_EQ(pow_int(1.0, UINT64_MAX), 1.0);
  EXPECT_EQ(pow_int(-1.0, UINT64_MAX), -1.0);
  EXPECT_EQ(pow_int(1.0000001, UINT64_MAX), kInf);
  EXPECT_EQ(bits_of(pow_int(0.9999999, UINT64_MAX)), bits_of(0.0));
  EXPECT_EQ(bits_of(pow_int(-0.0, 3)), bits_of(-0.0));
  EXPECT_EQ(bits_of(pow_int(-0.0, 2)), bits_of(0.0));
  EXPECT_EQ(pow_int(-kInf, 3), -kInf);
  EXPECT_EQ(pow_int(-kInf, 2), kInf);
  EXPECT_TRUE(std::isnan(pow_int(nan, 3)));
}

// cos_2pi is even, bit for bit; exp and log are monotone over consecutive doubles at the places
// where the reduction switches (binades, multiples of ln 2 / 2, the sqrt(2) switch of log) and
// cos_2pi is monotone across the quadrant and octant switches within [0, 1/2].
TEST(PortableMath, SymmetryAndMonotonicity) {
  Rng rng{6};
  for (int i = 0; i < 20000; ++i) {
    const double u = rng.uniform(-4.0, 4.0);
    ASSERT_EQ(bits_of(cos_2pi(u)), bits_of(cos_2pi(-u))) << "u = " << u;
  }
  // fn over the `steps` consecutive doubles from `steps / 2` below c is non-decreasing.
  auto check_increasing = [](double c, int steps, auto fn, const char* name) {
    double x = c;
    for (int i = 0; i < steps / 2; ++i) x = std::nextafter(x, -kInf);
    double prev = fn(x);
    for (int i = 0; i < steps; ++i) {
      x = std::nextafter(x, kInf);
      const double y = fn(x);
      ASSERT_GE(y, prev) << name << " at " << x;
      prev = y;
    }
  };
  auto exp_fn = [](double x) { return exp(x); };
  auto log_fn = [](double x) { return log(x); };
  auto neg_cos_fn = [](double u) { return -cos_2pi(u); };
  for (int j = -1075; j <= 1023; j += 3)
    check_increasing((j + 0.5) * 0.6931471805599453, 4000, exp_fn, "exp");
  for (double c : {0.5, 1.0, -1.0, 0x1p-1022, -0x1p-1022}) check_increasing(c, 4000, exp_fn, "exp");
  for (double c :
       {1.0, 1.4142135623730951, 0.70710678118654757, 2.0, 0x1p-1022, 0x1p-1000, 0x1p1000})
    check_increasing(c, 20000, log_fn, "log");
  for (double c : {0.125, 0.25, 0.375}) check_increasing(c, 20000, neg_cos_fn, "cos_2pi");
  check_increasing(0x1p-40, 20000, neg_cos_fn, "cos_2pi");
  check_increasing(std::nextafter(0.5, 0.0) - 10000 * 0x1p-53, 19000, neg_cos_fn, "cos_2pi");
}

// FNV-1a over the bytes of the output bit patterns (least significant byte first).
struct Fnv {
  uint64_t h = 0xcbf29ce484222325ULL;
  void add(double y) {
    uint64_t b = bits_of(y);
    for (int i = 0; i < 8; ++i, b >>= 8) h = (h ^ (b & 0xff)) * 0x100000001b3ULL;
  }
};

// The cross-machine reproducibility check: a CPU or build that computes any bit differently
// fails this. 10k fixed inputs per function (made from integers by exact operations, across the
// domain including overflow, underflow and the special cases), FNV-1a over the output bits.
TEST(PortableMath, PinnedChecksums) {
  Fnv fe, fl, fl1, fc, fp;
  Rng rng{7};
  for (int i = 0; i < 10000; ++i) {
    fe.add(exp(rng.uniform(-750.0, 712.0)));
    fl.add(log(rng.log_uniform(kMinSub, kInf)));  // includes +inf
    fl1.add(log1p((i & 1) != 0 ? -rng.unit() : rng.log_uniform(kMinSub, kDblMax)));
    fc.add(cos_2pi((i & 1) != 0 ? rng.uniform(-2.0, 2.0) : static_cast<double>(i) / 64));
    const double base = 0.9 + 0.1 * rng.unit();
    fp.add(pow_int(base, rng.next() % 10000000));
  }
  std::printf(
      "[ pmath    ] checksums exp %016llx log %016llx log1p %016llx cos_2pi %016llx "
      "pow_int %016llx\n",
      static_cast<unsigned long long>(fe.h), static_cast<unsigned long long>(fl.h),
      static_cast<unsigned long long>(fl1.h), static_cast<unsigned long long>(fc.h),
      static_cast<unsigned long long>(fp.h));
  EXPECT_EQ(fe.h, 0xb5af8c47bfdb21bdULL);
  EXPECT_EQ(fl.h, 0x0fb080d53be4feb6ULL);
  EXPECT_EQ(fl1.h, 0x483580b7adb91825ULL);
  EXPECT_EQ(fc.h, 0xf0664f2e1bc10841ULL);
  EXPECT_EQ(fp.h, 0x8974e9cfa2fdd44eULL);
}

}  // namespace
}  // namespace mf::pmath
