#include "operators/env/simple_spread.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <type_traits>

#include "base/counter_rng.h"
#include "operators/env/pettingzoo_rng.h"

namespace mf::env {
namespace {

// Envs processed together by the step kernel: agent-major scratch of kChunk lanes, so every
// inner loop runs over contiguous envs and vectorises.
constexpr int kChunk = 32;
// k * exp(v) == +0.0 exactly for every v below this: exp(-739) < 500 * 2^-1074, and
// 0.001 * x rounds to +0 for every x <= 500 * 2^-1074 (exp(v) itself is +0 below -745.2).
constexpr double kPenUnderflow = -739.0;
// glibc log1p(x) == x for exp(v) with v below this (x < 2^-57); checked by the tests.
constexpr double kLog1pIdentity = -40.0;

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

std::string env_agent(int e, int i) {
  return "env " + std::to_string(e) + " agent " + std::to_string(i);
}

}  // namespace

double contact_penetration(double v) {
  if (v < kPenUnderflow) return kContactMargin * 0.0;
  if (v < kLog1pIdentity) return kContactMargin * (0.0 + std::exp(v));
  return kContactMargin * (std::max(v, 0.0) + std::log1p(std::exp(-std::abs(v))));
}

SimpleSpread::SimpleSpread(const SpreadConfig& config)
    : n_(config.agents),
      e_(config.envs),
      first_env_(config.first_env),
      max_cycles_(config.max_cycles),
      local_ratio_(config.local_ratio),
      continuous_(config.continuous) {
  const size_t en = static_cast<size_t>(e_) * n_;
  for (std::vector<double>* v : {&px_, &py_, &vx_, &vy_, &lx_, &ly_, &rewards_, &local_, &nearest_})
    v->assign(en, 0.0);
  global_.assign(e_, 0.0);
  colliding_.assign(e_, 0);
  step_count_.assign(e_, 0);
  truncated_.assign(e_, 0);
  ready_.assign(e_, 0);
}

int64_t SimpleSpread::state_bytes(const SpreadConfig& c) {
  // As the constructor: nine doubles per (env, agent), one double, two int32 and two bytes per env.
  const int64_t en = static_cast<int64_t>(c.envs) * c.agents;
  return en * 9 * static_cast<int64_t>(sizeof(double)) +
         static_cast<int64_t>(c.envs) *
             (static_cast<int64_t>(sizeof(double)) + 2 * static_cast<int64_t>(sizeof(int32_t)) +
              2 * static_cast<int64_t>(sizeof(uint8_t)));
}

int64_t SimpleSpread::state_bytes() const {
  int64_t bytes = 0;
  for (const std::vector<double>* v :
       {&px_, &py_, &vx_, &vy_, &lx_, &ly_, &rewards_, &global_, &local_, &nearest_})
    bytes += static_cast<int64_t>(v->size() * sizeof(double));
  for (const std::vector<int32_t>* v : {&colliding_, &step_count_})
    bytes += static_cast<int64_t>(v->size() * sizeof(int32_t));
  for (const std::vector<uint8_t>* v : {&truncated_, &ready_})
    bytes += static_cast<int64_t>(v->size() * sizeof(uint8_t));
  return bytes;
}

std::string SimpleSpread::validate(const SpreadConfig& c) {
  if (c.agents < 1) return "agents must be >= 1 (got " + std::to_string(c.agents) + ")";
  if (c.envs < 1) return "envs must be >= 1 (got " + std::to_string(c.envs) + ")";
  if (c.max_cycles < 1) return "max_cycles must be >= 1 (got " + std::to_string(c.max_cycles) + ")";
  const int job = c.job_envs == 0 ? c.envs : c.job_envs;
  if (c.first_env < 0 || static_cast<int64_t>(c.first_env) + c.envs > job)
    return "envs [first_env, first_env + envs) = [" + std::to_string(c.first_env) + ", " +
           std::to_string(static_cast<int64_t>(c.first_env) + c.envs) +
           ") must lie inside the job's job_envs = " + std::to_string(job);
  if (std::string m = check_local_ratio(c.local_ratio); !m.empty()) return m;
  return "";
}

std::string SimpleSpread::check_local_ratio(double r) {
  if (!(r >= 0.0 && r <= 1.0)) {
    std::ostringstream s;
    s << "local_ratio must satisfy 0 <= local_ratio <= 1 (got " << r << ")";
    return s.str();
  }
  return "";
}

std::string SimpleSpread::check_rows(int begin, int end) const {
  if (begin < 0 || end > e_ || begin > end) {
    return "env rows [" + std::to_string(begin) + ", " + std::to_string(end) +
           ") are outside [0, " + std::to_string(e_) + ")";
  }
  return "";
}

void SimpleSpread::clear_outputs(int begin, int end) {
  const size_t b = static_cast<size_t>(begin) * n_, f = static_cast<size_t>(end) * n_;
  std::fill(rewards_.begin() + b, rewards_.begin() + f, 0.0);
  std::fill(local_.begin() + b, local_.begin() + f, 0.0);
  std::fill(nearest_.begin() + b, nearest_.begin() + f, 0.0);
  std::fill(global_.begin() + begin, global_.begin() + end, 0.0);
  std::fill(colliding_.begin() + begin, colliding_.begin() + end, 0);
  std::fill(step_count_.begin() + begin, step_count_.begin() + end, 0);
  std::fill(truncated_.begin() + begin, truncated_.begin() + end, uint8_t{0});
  std::fill(ready_.begin() + begin, ready_.begin() + end, uint8_t{1});
}

void SimpleSpread::reset(uint64_t seed, uint64_t episode) {
  reset_rows(0, e_, seed, episode);
}

void SimpleSpread::reset_rows(int begin, int end, uint64_t seed, uint64_t episode) {
  const rng::StreamKey key = rng::StreamKey::make(seed, rng::stream_id("env.reset"), episode, 0);
  const int n = n_;
  for (int e = begin; e < end; ++e) {
    for (int i = 0; i < n; ++i) {
      const size_t q = static_cast<size_t>(e) * n + i;
      px_[q] = -1.0 + 2.0 * key.uniform(first_env_ + e, i, 0);
      py_[q] = -1.0 + 2.0 * key.uniform(first_env_ + e, i, 1);
      vx_[q] = 0.0;
      vy_[q] = 0.0;
    }
    for (int k = 0; k < n; ++k) {
      const size_t q = static_cast<size_t>(e) * n + k;
      lx_[q] = -1.0 + 2.0 * key.uniform(first_env_ + e, n + k, 0);
      ly_[q] = -1.0 + 2.0 * key.uniform(first_env_ + e, n + k, 1);
    }
  }
  clear_outputs(begin, end);
}

void SimpleSpread::reset_pettingzoo(int env, uint64_t seed) {
  Pcg64 gen(seed);
  const size_t o = static_cast<size_t>(env) * n_;
  for (int i = 0; i < n_; ++i) {
    px_[o + i] = gen.uniform_pm1();
    py_[o + i] = gen.uniform_pm1();
    vx_[o + i] = 0.0;
    vy_[o + i] = 0.0;
  }
  for (int k = 0; k < n_; ++k) {
    lx_[o + k] = gen.uniform_pm1();
    ly_[o + k] = gen.uniform_pm1();
  }
  clear_outputs(env, env + 1);
}

void SimpleSpread::set_state(int env, const double* agent_pos, const double* agent_vel,
                             const double* landmark_pos) {
  const size_t o = static_cast<size_t>(env) * n_;
  for (int i = 0; i < n_; ++i) {
    px_[o + i] = agent_pos[2 * i];
    py_[o + i] = agent_pos[2 * i + 1];
    vx_[o + i] = agent_vel[2 * i];
    vy_[o + i] = agent_vel[2 * i + 1];
    lx_[o + i] = landmark_pos[2 * i];
    ly_[o + i] = landmark_pos[2 * i + 1];
  }
  clear_outputs(env, env + 1);
}

void SimpleSpread::get_state(int env, double* agent_pos, double* agent_vel,
                             double* landmark_pos) const {
  const size_t o = static_cast<size_t>(env) * n_;
  for (int i = 0; i < n_; ++i) {
    if (agent_pos) agent_pos[2 * i] = px_[o + i], agent_pos[2 * i + 1] = py_[o + i];
    if (agent_vel) agent_vel[2 * i] = vx_[o + i], agent_vel[2 * i + 1] = vy_[o + i];
    if (landmark_pos) landmark_pos[2 * i] = lx_[o + i], landmark_pos[2 * i + 1] = ly_[o + i];
  }
}

// Lane loops of the step kernel. Each is a separate function with __restrict parameters (GCC
// honours restrict on parameters, also after inlining) over kChunk contiguous env lanes.
namespace {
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
}  // namespace

// One physics step (spec section 4) plus rewards (section 6) for env rows [begin, end).
// kN > 0 fixes the agent count at compile time (unrolled agent and pair loops); kN == 0 is the
// general path. Envs are processed in chunks of kChunk lanes, transposed into agent-major
// scratch so that every arithmetic loop runs over contiguous envs (SIMD). Lanes past the end
// of a partial chunk compute garbage that is never written back.
template <int kN, bool kContinuous>
void SimpleSpread::step_kernel(int begin, int end, const void* actions) {
  const int n = kN > 0 ? kN : n_;
  const int np = n * (n - 1) / 2;
  Scratch& s = thread_scratch(n);
  const double lr = local_ratio_;
  const double glr = 1.0 - lr;

  for (int c0 = begin; c0 < end; c0 += C) {
    const int m = std::min(C, end - c0);
    const size_t base = static_cast<size_t>(c0) * n;

    to_lanes<kN>(px_.data() + base, s.qx, m, n);
    to_lanes<kN>(py_.data() + base, s.qy, m, n);
    to_lanes<kN>(vx_.data() + base, s.wx, m, n);
    to_lanes<kN>(vy_.data() + base, s.wy, m, n);
    to_lanes<kN>(lx_.data() + base, s.lqx, m, n);
    to_lanes<kN>(ly_.data() + base, s.lqy, m, n);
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
    // (compacted, scalar glibc calls).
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
    from_lanes<kN>(s.qx, px_.data() + base, m, n);
    from_lanes<kN>(s.qy, py_.data() + base, m, n);
    from_lanes<kN>(s.wx, vx_.data() + base, m, n);
    from_lanes<kN>(s.wy, vy_.data() + base, m, n);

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
    write_rewards<kN>(s.loc, s.glob, s.dist, rewards_.data() + base, local_.data() + base,
                      nearest_.data() + base, glr, lr, m, n);
    for (int l = 0; l < m; ++l) {
      const int e = c0 + l;
      global_[e] = s.glob[l];
      colliding_[e] = s.pc[l];
      const int t = step_count_[e] + 1;
      step_count_[e] = t;
      truncated_[e] = t >= max_cycles_ ? 1 : 0;
    }
  }
}

namespace {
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
}  // namespace

void SimpleSpread::step_rows(int begin, int end, const int32_t* actions) {
  dispatch_agents(n_,
                  [&](auto kn) { step_kernel<decltype(kn)::value, false>(begin, end, actions); });
}

void SimpleSpread::step_continuous_rows(int begin, int end, const float* actions) {
  dispatch_agents(n_,
                  [&](auto kn) { step_kernel<decltype(kn)::value, true>(begin, end, actions); });
}

std::string SimpleSpread::check_actions(const int32_t* actions, int begin, int end) const {
  if (std::string m = check_rows(begin, end); !m.empty()) return m;
  for (int e = begin; e < end; ++e) {
    for (int i = 0; i < n_; ++i) {
      const int32_t a = actions[static_cast<size_t>(e) * n_ + i];
      if (a < 0 || a >= kActions) {
        return "action of " + env_agent(e, i) + " is " + std::to_string(a) +
               ", outside the discrete range 0..4";
      }
    }
  }
  return "";
}

std::string SimpleSpread::check_continuous_actions(const float* actions, int begin, int end) const {
  if (std::string m = check_rows(begin, end); !m.empty()) return m;
  for (int e = begin; e < end; ++e) {
    for (int i = 0; i < n_; ++i) {
      for (int j = 0; j < kActions; ++j) {
        const float a = actions[(static_cast<size_t>(e) * n_ + i) * kActions + j];
        if (!std::isfinite(a)) {
          std::ostringstream s;
          s << "continuous action of " << env_agent(e, i) << " component " << j << " is " << a
            << " (must be finite; finite values are clipped to [0, 1])";
          return s.str();
        }
      }
    }
  }
  return "";
}

std::string SimpleSpread::check_can_step(int begin, int end) const {
  if (std::string m = check_rows(begin, end); !m.empty()) return m;
  for (int e = begin; e < end; ++e) {
    if (!ready_[e]) return "env " + std::to_string(e) + " has not been reset; call reset first";
    if (step_count_[e] >= max_cycles_) {
      return "env " + std::to_string(e) + " episode is truncated (step " +
             std::to_string(step_count_[e]) + " of max_cycles " + std::to_string(max_cycles_) +
             "); call reset before stepping again";
    }
  }
  return "";
}

// Observation of agent i (spec section 5): v_i, p_i, L_k - p_i, p_j - p_i (j != i), zeros.
template <int kN, typename T>
void SimpleSpread::observe_kernel(int begin, int end, T* obs) const {
  const int n = kN > 0 ? kN : n_;
  const int od = 6 * n;
  for (int e = begin; e < end; ++e) {
    const size_t o = static_cast<size_t>(e) * n;
    const double* __restrict x = px_.data() + o;
    const double* __restrict y = py_.data() + o;
    const double* __restrict u = vx_.data() + o;
    const double* __restrict w = vy_.data() + o;
    const double* __restrict kx = lx_.data() + o;
    const double* __restrict ky = ly_.data() + o;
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

void SimpleSpread::observe_rows(int begin, int end, float* obs) const {
  dispatch_agents(n_,
                  [&](auto kn) { observe_kernel<decltype(kn)::value, float>(begin, end, obs); });
}

void SimpleSpread::observe_f64_rows(int begin, int end, double* obs) const {
  dispatch_agents(n_,
                  [&](auto kn) { observe_kernel<decltype(kn)::value, double>(begin, end, obs); });
}

namespace {
void interleave_rows(const double* x, const double* y, size_t b, size_t f, float* out) {
  for (size_t q = b; q < f; ++q) {
    out[2 * q] = static_cast<float>(x[q]);
    out[2 * q + 1] = static_cast<float>(y[q]);
  }
}
}  // namespace

void SimpleSpread::positions_rows(int begin, int end, float* pos) const {
  interleave_rows(px_.data(), py_.data(), static_cast<size_t>(begin) * n_,
                  static_cast<size_t>(end) * n_, pos);
}
void SimpleSpread::velocities_rows(int begin, int end, float* vel) const {
  interleave_rows(vx_.data(), vy_.data(), static_cast<size_t>(begin) * n_,
                  static_cast<size_t>(end) * n_, vel);
}
void SimpleSpread::landmarks_rows(int begin, int end, float* lm) const {
  interleave_rows(lx_.data(), ly_.data(), static_cast<size_t>(begin) * n_,
                  static_cast<size_t>(end) * n_, lm);
}

SpreadState SimpleSpread::save_state() const {
  SpreadState s;
  s.agents = n_;
  s.envs = e_;
  s.max_cycles = max_cycles_;
  s.local_ratio = local_ratio_;
  s.continuous = continuous_;
  const size_t en = static_cast<size_t>(e_) * n_;
  s.agent_pos.resize(2 * en);
  s.agent_vel.resize(2 * en);
  s.landmark_pos.resize(2 * en);
  for (size_t q = 0; q < en; ++q) {
    s.agent_pos[2 * q] = px_[q];
    s.agent_pos[2 * q + 1] = py_[q];
    s.agent_vel[2 * q] = vx_[q];
    s.agent_vel[2 * q + 1] = vy_[q];
    s.landmark_pos[2 * q] = lx_[q];
    s.landmark_pos[2 * q + 1] = ly_[q];
  }
  s.step_count = step_count_;
  s.ready = ready_;
  return s;
}

std::string SimpleSpread::load_state(const SpreadState& s) {
  const size_t en = static_cast<size_t>(e_) * n_;
  if (s.agents != n_ || s.envs != e_) {
    return "saved state has agents=" + std::to_string(s.agents) +
           " envs=" + std::to_string(s.envs) + ", this env has agents=" + std::to_string(n_) +
           " envs=" + std::to_string(e_);
  }
  if (s.agent_pos.size() != 2 * en || s.agent_vel.size() != 2 * en ||
      s.landmark_pos.size() != 2 * en || s.step_count.size() != static_cast<size_t>(e_) ||
      s.ready.size() != static_cast<size_t>(e_)) {
    return "saved state arrays do not have the sizes of agents=" + std::to_string(n_) +
           " envs=" + std::to_string(e_);
  }
  if (std::string m = check_local_ratio(s.local_ratio); !m.empty()) return "saved state: " + m;
  max_cycles_ = s.max_cycles;
  local_ratio_ = s.local_ratio;
  for (size_t q = 0; q < en; ++q) {
    px_[q] = s.agent_pos[2 * q];
    py_[q] = s.agent_pos[2 * q + 1];
    vx_[q] = s.agent_vel[2 * q];
    vy_[q] = s.agent_vel[2 * q + 1];
    lx_[q] = s.landmark_pos[2 * q];
    ly_[q] = s.landmark_pos[2 * q + 1];
  }
  clear_outputs(0, e_);
  step_count_ = s.step_count;
  ready_ = s.ready;
  for (int e = 0; e < e_; ++e) truncated_[e] = step_count_[e] >= max_cycles_ ? 1 : 0;
  return "";
}

}  // namespace mf::env
