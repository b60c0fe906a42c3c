// The hot loops of simple_spread_v3 (step and observe), compiled once per SIMD target and
// chosen at run time (Highway's dynamic dispatch, the same target as the nn kernels; `marlflow
// --simd` restricts both). Like operators/nn/gemm_kernels.cc this file is compiled for the
// x86-64-v2 baseline whatever MF_ARCH is, and Highway re-includes it once per target with that
// target's instruction set enabled, so the compiler vectorises the same lane loops for SSE4,
// AVX2 and AVX-512.
//
// The same bits on every target: the loops are plain C++ over doubles (+, -, *, /, sqrt, compares
// and selects, all correctly rounded IEEE operations, never contracted into FMA because the
// project compiles with -ffp-contract=off), each lane independent of the others, and no sum is
// reassociated (no -ffast-math). The transcendentals (contact_penetration) are scalar calls of
// base/portable_math.h, made by the same code on every target and CPU.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <type_traits>
#include <vector>

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "operators/env/step_kernels.cc"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include "operators/env/simple_spread.h"
#include "operators/env/step_kernels.h"

HWY_BEFORE_NAMESPACE();
namespace mf::env::kernels::HWY_NAMESPACE {
namespace {

// Envs processed together by the step kernel: agent-major scratch of kChunk lanes, so every
// inner loop runs over contiguous envs and vectorises.
constexpr int kChunk = 32;

// Per-thread scratch for the step kernel, grown on first use (no allocation afterwards).
struct Scratch {
  std::vector<double> buf;
  std::vector<int32_t> idx;
  int n = -1;
  double *qx, *qy, *wx, *wy, *fx, *fy, *lqx, *lqy, *loc, *ab;
  double *dist, *vv, *pen, *glob;
  int32_t* pc;

  void ensure(int agents) {
    if (n == agents) return;
    n = agents;
    const size_t pairs = static_cast<size_t>(agents) * (agents - 1) / 2;
    const size_t per_agent = static_cast<size_t>(agents) * kChunk;
    // Pair rows also hold the N nearest-landmark distances after the contact phase.
    const size_t per_pair = std::max(pairs, static_cast<size_t>(agents)) * kChunk;
    // Grow-only: envs of different N stepped on one thread re-point, never re-allocate twice.
    const size_t need = 10 * per_agent + 3 * per_pair + kChunk;
    if (buf.size() < need) buf.assign(need, 0.0);
    if (idx.size() < pairs * kChunk + kChunk) idx.assign(pairs * kChunk + kChunk, 0);
    double* p = buf.data();
    for (double** a : {&qx, &qy, &wx, &wy, &fx, &fy, &lqx, &lqy, &loc, &ab}) {
      *a = p;
      p += per_agent;
    }
    dist = p;
    p += per_pair;
    vv = p;
    p += per_pair;
    pen = p;
    p += per_pair;
    glob = p;
    pc = idx.data() + pairs * kChunk;
  }
};

Scratch& thread_scratch(int agents) {
  thread_local Scratch s;
  s.ensure(agents);
  return s;
}

// Lane loops of the step kernel. Each is a separate function with __restrict parameters (GCC
// honours restrict on parameters, also after inlining) over kChunk contiguous env lanes.
constexpr int C = kChunk;

inline void lanes_pair_geometry(const double* __restrict ax, const double* __restrict ay,
                                const double* __restrict bx, const double* __restrict by,
                                double* __restrict dist, double* __restrict vv,
                                double* __restrict pen) {
  for (int l = 0; l < C; ++l) {
    const double dx = ax[l] - bx[l];
    const double dy = ay[l] - by[l];
    const double d = std::sqrt(dx * dx + dy * dy);
    dist[l] = d;
    vv[l] = -(d - kDistMin) / kContactMargin;
    pen[l] = 0.0;  // = k * softplus(v) whenever it underflows (v < -739)
  }
}

inline void lanes_pair_force(const double* __restrict ax, const double* __restrict ay,
                             const double* __restrict bx, const double* __restrict by,
                             const double* __restrict dist, const double* __restrict pen,
                             double* __restrict fax, double* __restrict fay, double* __restrict fbx,
                             double* __restrict fby) {
  for (int l = 0; l < C; ++l) {
    const double dx = ax[l] - bx[l];
    const double dy = ay[l] - by[l];
    const double gx = ((kContactForce * dx) / dist[l]) * pen[l];
    const double gy = ((kContactForce * dy) / dist[l]) * pen[l];
    fax[l] = gx + fax[l];
    fay[l] = gy + fay[l];
    fbx[l] = (-gx) + fbx[l];
    fby[l] = (-gy) + fby[l];
  }
}

inline void lanes_integrate(double* __restrict qx, double* __restrict qy, double* __restrict wx,
                            double* __restrict wy, const double* __restrict fx,
                            const double* __restrict fy) {
  for (int l = 0; l < C; ++l) {
    qx[l] = qx[l] + wx[l] * kDt;
    qy[l] = qy[l] + wy[l] * kDt;
    const double ux = wx[l] * kVelocityKeep;
    const double uy = wy[l] * kVelocityKeep;
    wx[l] = ux + fx[l] * kDt;
    wy[l] = uy + fy[l] * kDt;
  }
}

// sqrt(s) < 0.3  <=>  s < kCollideSq, because IEEE sqrt is correctly rounded and monotonic;
// kCollideSq is the smallest double whose sqrt is >= 0.3 (found once, exactly).
double collide_sq_threshold() {
  double t = kDistMin * kDistMin;
  while (std::sqrt(t) >= kDistMin) t = std::nextafter(t, 0.0);
  while (std::sqrt(t) < kDistMin) t = std::nextafter(t, 1.0);
  return t;
}
const double kCollideSq = collide_sq_threshold();

inline void lanes_collision(const double* __restrict ax, const double* __restrict ay,
                            const double* __restrict bx, const double* __restrict by,
                            double* __restrict la, double* __restrict lb, int32_t* __restrict pc,
                            double threshold) {
  for (int l = 0; l < C; ++l) {
    const double dx = ax[l] - bx[l];
    const double dy = ay[l] - by[l];
    const bool hit = dx * dx + dy * dy < threshold;
    la[l] -= hit ? 1.0 : 0.0;
    lb[l] -= hit ? 1.0 : 0.0;
    pc[l] += hit ? 1 : 0;
  }
}

// min_j sqrt(s_j) == sqrt(min_j s_j) exactly (sqrt is monotonic), so D_k needs one sqrt.
inline void lanes_landmark_min_sq(const double* __restrict ax, const double* __restrict ay,
                                  const double* __restrict kx, const double* __restrict ky,
                                  double* __restrict sk) {
  for (int l = 0; l < C; ++l) {
    const double dx = ax[l] - kx[l];
    const double dy = ay[l] - ky[l];
    const double s2 = dx * dx + dy * dy;
    sk[l] = s2 < sk[l] ? s2 : sk[l];
  }
}

inline void lanes_sqrt_sub(double* __restrict g, double* __restrict dk) {
  for (int l = 0; l < C; ++l) {
    dk[l] = std::sqrt(dk[l]);
    g[l] = g[l] - dk[l];
  }
}

inline void lanes_fill(double* __restrict a, double v, int count) {
  for (int l = 0; l < count; ++l) a[l] = v;
}

inline void lanes_max(double* __restrict a, const double* __restrict v) {
  for (int l = 0; l < C; ++l) a[l] = v[l] > a[l] ? v[l] : a[l];
}

// ab[l] = 1 when every contact force on this agent is provably absorbed (both axes), given
// vmax[l] = the largest v over the agent's pairs, u = control force, w = 0.75 v. If
// vmax < -40: |f| <= 0.1 exp(v) (1 + 4 eps) < 4.3e-19 for each pair. Per axis, with u != 0:
// u + f == u when |f| < |u| 2^-54, true for |u| > 0.01. With u == 0: |fl(F * 0.1)| <
// (N - 1) 4.3e-20 < |w| 2^-54 for |w| > N 1e-3, so w + F * 0.1 == w.
inline void lanes_absorbable(const double* __restrict vmax, const double* __restrict ux,
                             const double* __restrict uy, const double* __restrict wx,
                             const double* __restrict wy, double* __restrict ab, double w_min) {
  for (int l = 0; l < C; ++l) {
    const double ax = std::abs(ux[l]), ay = std::abs(uy[l]);
    const double bx = std::abs(wx[l] * kVelocityKeep), by = std::abs(wy[l] * kVelocityKeep);
    // Bitwise (branch-free) logic so the loop vectorises.
    const bool okx = (ax > 0.01) | ((ax == 0.0) & (bx > w_min));
    const bool oky = (ay > 0.01) | ((ay == 0.0) & (by > w_min));
    ab[l] = ((vmax[l] < kLog1pIdentity) & okx & oky) ? 1.0 : 0.0;
  }
}

// Env-major [m][n] rows -> agent-major lanes [n][C].
template <int kN>
inline void to_lanes(const double* __restrict src, double* __restrict dst, int m, int rn) {
  const int n = kN > 0 ? kN : rn;
  for (int l = 0; l < m; ++l)
    for (int i = 0; i < n; ++i) dst[i * C + l] = src[l * n + i];
}

template <int kN>
inline void from_lanes(const double* __restrict src, double* __restrict dst, int m, int rn) {
  const int n = kN > 0 ? kN : rn;
  for (int l = 0; l < m; ++l)
    for (int i = 0; i < n; ++i) dst[l * n + i] = src[i * C + l];
}

template <int kN>
inline void discrete_force(const int32_t* __restrict a, double* __restrict fx,
                           double* __restrict fy, int m, int rn) {
  const int n = kN > 0 ? kN : rn;
  for (int l = 0; l < m; ++l) {
    for (int i = 0; i < n; ++i) {
      const int32_t act = a[l * n + i];
      fx[i * C + l] = act == 1 ? -kSensitivity : (act == 2 ? kSensitivity : 0.0);
      fy[i * C + l] = act == 3 ? -kSensitivity : (act == 4 ? kSensitivity : 0.0);
    }
  }
}

template <int kN>
inline void continuous_force(const float* __restrict a, double* __restrict fx,
                             double* __restrict fy, int m, int rn) {
  const int n = kN > 0 ? kN : rn;
  for (int l = 0; l < m; ++l) {
    for (int i = 0; i < n; ++i) {
      const float* ai = a + (l * n + i) * kActions;
      float c[kActions];
      for (int j = 0; j < kActions; ++j) c[j] = std::min(std::max(ai[j], 0.0f), 1.0f);
      // Float32 differences (spec section 3), widened, times 5; + 0.0 is the zero motor noise.
      const float dxf = c[2] - c[1];
      const float dyf = c[4] - c[3];
      fx[i * C + l] = kSensitivity * static_cast<double>(dxf) + 0.0;
      fy[i * C + l] = kSensitivity * static_cast<double>(dyf) + 0.0;
    }
  }
}

template <int kN>
inline void write_rewards(const double* __restrict loc, const double* __restrict glob,
                          const double* __restrict nearest, double* __restrict rew,
                          double* __restrict lo, double* __restrict ne, double glr, double lr,
                          int m, int rn) {
  const int n = kN > 0 ? kN : rn;
  for (int l = 0; l < m; ++l) {
    for (int i = 0; i < n; ++i) {
      const double ci = loc[i * C + l];
      lo[l * n + i] = ci;
      rew[l * n + i] = glob[l] * glr + ci * lr;
      ne[l * n + i] = nearest[i * C + l];
    }
  }
}

// One physics step (spec section 4) plus rewards (section 6) for env rows [begin, end).
// kN > 0 fixes the agent count at compile time (unrolled agent and pair loops); kN == 0 is the
// general path. Envs are processed in chunks of kChunk lanes, transposed into agent-major
// scratch so that every arithmetic loop runs over contiguous envs (SIMD). Lanes past the end
// of a partial chunk compute garbage that is never written back.
template <int kN, bool kContinuous>
void step_kernel(const StepArrays& w, int begin, int end, const void* actions) {
  const int n = kN > 0 ? kN : w.n;
  const int np = n * (n - 1) / 2;
  Scratch& s = thread_scratch(n);
  const double lr = w.local_ratio;
  const double glr = 1.0 - lr;

  for (int c0 = begin; c0 < end; c0 += C) {
    const int m = std::min(C, end - c0);
    const size_t base = static_cast<size_t>(c0) * n;

    to_lanes<kN>(w.px + base, s.qx, m, n);
    to_lanes<kN>(w.py + base, s.qy, m, n);
    to_lanes<kN>(w.vx + base, s.wx, m, n);
    to_lanes<kN>(w.vy + base, s.wy, m, n);
    to_lanes<kN>(w.lx + base, s.lqx, m, n);
    to_lanes<kN>(w.ly + base, s.lqy, m, n);
    // Control forces F = u (+ 0.0 motor noise; discrete u never is -0, so it is omitted).
    if constexpr (kContinuous) {
      continuous_force<kN>(static_cast<const float*>(actions) + base * kActions, s.fx, s.fy, m, n);
    } else {
      discrete_force<kN>(static_cast<const int32_t*>(actions) + base, s.fx, s.fy, m, n);
    }

    // Contact geometry per agent pair (a < b), pre-step positions.
    for (int a = 0, p = 0; a < n; ++a) {
      for (int b = a + 1; b < n; ++b, ++p) {
        lanes_pair_geometry(s.qx + a * C, s.qy + a * C, s.qx + b * C, s.qy + b * C, s.dist + p * C,
                            s.vv + p * C, s.pen + p * C);
      }
    }
    // Pairs whose force is provably absorbed need no transcendental either: if every pair of
    // agent a has v < -40 (gap > 0.04, |f| < 1e-18), then per axis either the control force
    // u != 0 absorbs each f exactly (u + f == u), or u == 0 and the velocity term absorbs the
    // whole force sum (w + F * 0.1 == w, w = 0.75 v != 0); the step's result is then identical
    // with f = 0. A pair is skipped only when both of its agents are absorbable; any other pair
    // is computed exactly, which is correct whatever its agents are.
    const double w_min = 1e-3 * n;
    if (np > 0) {
      for (int i = 0; i < n; ++i)
        lanes_fill(s.loc + i * C, -std::numeric_limits<double>::infinity(), C);
      for (int a = 0, p = 0; a < n; ++a) {
        for (int b = a + 1; b < n; ++b, ++p) {
          lanes_max(s.loc + a * C, s.vv + p * C);
          lanes_max(s.loc + b * C, s.vv + p * C);
        }
      }
      for (int i = 0; i < n; ++i) {
        lanes_absorbable(s.loc + i * C, s.fx + i * C, s.fy + i * C, s.wx + i * C, s.wy + i * C,
                         s.ab + i * C, w_min);
      }
    }
    // Transcendentals only where the penetration neither underflows nor is absorbed
    // (compacted, scalar portable_math calls).
    {
      int32_t* __restrict idx = s.idx.data();
      const double* __restrict vv = s.vv;
      const double* __restrict ab = s.ab;
      int cnt = 0;
      for (int a = 0, p = 0; a < n; ++a) {
        for (int b = a + 1; b < n; ++b, ++p) {
          for (int l = 0; l < m; ++l) {
            const int q = p * C + l;
            const bool skip = (ab[a * C + l] != 0.0) & (ab[b * C + l] != 0.0);
            idx[cnt] = q;
            cnt += ((vv[q] >= kPenUnderflow) & !skip) ? 1 : 0;
          }
        }
      }
      for (int r = 0; r < cnt; ++r) s.pen[idx[r]] = contact_penetration(vv[idx[r]]);
    }
    // Contact forces, accumulated in pair order: F_a = f + F_a, F_b = (-f) + F_b.
    for (int a = 0, p = 0; a < n; ++a) {
      for (int b = a + 1; b < n; ++b, ++p) {
        lanes_pair_force(s.qx + a * C, s.qy + a * C, s.qx + b * C, s.qy + b * C, s.dist + p * C,
                         s.pen + p * C, s.fx + a * C, s.fy + a * C, s.fx + b * C, s.fy + b * C);
      }
    }
    // Integration: p += v*dt (old v); v *= 0.75; v += (F/m)*dt.
    for (int i = 0; i < n; ++i) {
      lanes_integrate(s.qx + i * C, s.qy + i * C, s.wx + i * C, s.wy + i * C, s.fx + i * C,
                      s.fy + i * C);
    }
    from_lanes<kN>(s.qx, w.px + base, m, n);
    from_lanes<kN>(s.qy, w.py + base, m, n);
    from_lanes<kN>(s.wx, w.vx + base, m, n);
    from_lanes<kN>(s.wy, w.vy + base, m, n);

    // Collision term from the post-step positions: pairs strictly closer than 0.3.
    lanes_fill(s.loc, 0.0, n * C);
    for (int l = 0; l < C; ++l) s.pc[l] = 0;
    for (int a = 0; a < n; ++a) {
      for (int b = a + 1; b < n; ++b) {
        lanes_collision(s.qx + a * C, s.qy + a * C, s.qx + b * C, s.qy + b * C, s.loc + a * C,
                        s.loc + b * C, s.pc, kCollideSq);
      }
    }
    // Global term: G = ((0 - D_0) - D_1) - ..., D_k = min_j |p_j - L_k| (kept in s.dist rows).
    lanes_fill(s.glob, 0.0, C);
    for (int k = 0; k < n; ++k) {
      double* dk = s.dist + k * C;
      lanes_fill(dk, std::numeric_limits<double>::infinity(), C);
      for (int j = 0; j < n; ++j)
        lanes_landmark_min_sq(s.qx + j * C, s.qy + j * C, s.lqx + k * C, s.lqy + k * C, dk);
      lanes_sqrt_sub(s.glob, dk);
    }
    write_rewards<kN>(s.loc, s.glob, s.dist, w.rewards + base, w.local + base, w.nearest + base,
                      glr, lr, m, n);
    for (int l = 0; l < m; ++l) {
      const int e = c0 + l;
      w.global[e] = s.glob[l];
      w.colliding[e] = s.pc[l];
      const int t = w.step_count[e] + 1;
      w.step_count[e] = t;
      w.truncated[e] = t >= w.max_cycles ? 1 : 0;
    }
  }
}

template <typename Fn>
void dispatch_agents(int n, Fn&& fn) {
  switch (n) {
    case 1:
      fn(std::integral_constant<int, 1>{});
      break;
    case 2:
      fn(std::integral_constant<int, 2>{});
      break;
    case 3:
      fn(std::integral_constant<int, 3>{});
      break;
    case 4:
      fn(std::integral_constant<int, 4>{});
      break;
    case 5:
      fn(std::integral_constant<int, 5>{});
      break;
    case 6:
      fn(std::integral_constant<int, 6>{});
      break;
    case 7:
      fn(std::integral_constant<int, 7>{});
      break;
    case 8:
      fn(std::integral_constant<int, 8>{});
      break;
    default:
      fn(std::integral_constant<int, 0>{});
      break;
  }
}

// Observation of agent i (spec section 5): v_i, p_i, L_k - p_i, p_j - p_i (j != i), zeros.
template <int kN, typename T>
void observe_kernel(const ObserveArrays& arr, int begin, int end, T* obs) {
  const int n = kN > 0 ? kN : arr.n;
  const int od = 6 * n;
  for (int e = begin; e < end; ++e) {
    const size_t o = static_cast<size_t>(e) * n;
    const double* __restrict x = arr.px + o;
    const double* __restrict y = arr.py + o;
    const double* __restrict u = arr.vx + o;
    const double* __restrict w = arr.vy + o;
    const double* __restrict kx = arr.lx + o;
    const double* __restrict ky = arr.ly + o;
    T* __restrict out = obs + o * od;
    for (int i = 0; i < n; ++i) {
      T* __restrict r = out + i * od;
      const double xi = x[i], yi = y[i];
      r[0] = static_cast<T>(u[i]);
      r[1] = static_cast<T>(w[i]);
      r[2] = static_cast<T>(xi);
      r[3] = static_cast<T>(yi);
      for (int k = 0; k < n; ++k) {
        r[4 + 2 * k] = static_cast<T>(kx[k] - xi);
        r[5 + 2 * k] = static_cast<T>(ky[k] - yi);
      }
      T* __restrict ro = r + 4 + 2 * n;
      for (int j = 0; j < i; ++j) {
        ro[2 * j] = static_cast<T>(x[j] - xi);
        ro[2 * j + 1] = static_cast<T>(y[j] - yi);
      }
      for (int j = i + 1; j < n; ++j) {
        ro[2 * j - 2] = static_cast<T>(x[j] - xi);
        ro[2 * j - 1] = static_cast<T>(y[j] - yi);
      }
      T* __restrict rc = r + 4 * n + 2;
      for (int j = 0; j < 2 * (n - 1); ++j) rc[j] = T(0);
    }
  }
}

}  // namespace

void StepDiscrete(const StepArrays& w, int begin, int end, const int32_t* actions) {
  dispatch_agents(
      w.n, [&](auto kn) { step_kernel<decltype(kn)::value, false>(w, begin, end, actions); });
}

void StepContinuous(const StepArrays& w, int begin, int end, const float* actions) {
  dispatch_agents(w.n,
                  [&](auto kn) { step_kernel<decltype(kn)::value, true>(w, begin, end, actions); });
}

void ObserveF32(const ObserveArrays& w, int begin, int end, float* obs) {
  dispatch_agents(w.n,
                  [&](auto kn) { observe_kernel<decltype(kn)::value, float>(w, begin, end, obs); });
}

void ObserveF64(const ObserveArrays& w, int begin, int end, double* obs) {
  dispatch_agents(
      w.n, [&](auto kn) { observe_kernel<decltype(kn)::value, double>(w, begin, end, obs); });
}

}  // namespace mf::env::kernels::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace mf::env::kernels {

HWY_EXPORT(StepDiscrete);
HWY_EXPORT(StepContinuous);
HWY_EXPORT(ObserveF32);
HWY_EXPORT(ObserveF64);

void step_discrete(const StepArrays& w, int begin, int end, const int32_t* actions) {
  HWY_DYNAMIC_DISPATCH(StepDiscrete)(w, begin, end, actions);
}
void step_continuous(const StepArrays& w, int begin, int end, const float* actions) {
  HWY_DYNAMIC_DISPATCH(StepContinuous)(w, begin, end, actions);
}
void observe(const ObserveArrays& w, int begin, int end, float* obs) {
  HWY_DYNAMIC_DISPATCH(ObserveF32)(w, begin, end, obs);
}
void observe(const ObserveArrays& w, int begin, int end, double* obs) {
  HWY_DYNAMIC_DISPATCH(ObserveF64)(w, begin, end, obs);
}

}  // namespace mf::env::kernels
#endif  // HWY_ONCE
