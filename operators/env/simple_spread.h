// simple_spread_v3 (PettingZoo MPE 1.25.0), re-implemented from shared/spec/simple_spread_v3.md.
//
// Vectorised over E envs x N agents, structure of arrays, env-major (index e*N + i), separate x
// and y arrays. Physics in double, bit-for-bit with the reference (loop and expression orders of
// the spec, compiled with -ffp-contract=off); observations are converted to float at the output.
//
// Every *_rows(begin, end, ...) function touches only env rows [begin, end) of the state and of the
// per-env outputs, so callers may run disjoint row ranges concurrently (sharding over env blocks).
// The hot functions (step_rows, observe_rows, ...) never check their inputs, never allocate after
// the first call on a thread, and take no locks; check_* functions validate separately.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "operators/env/step_kernels.h"

namespace mf::env {

struct SpreadConfig {
  int agents = 3;
  int envs = 1;
  int max_cycles = 25;
  double local_ratio = 0.5;
  bool continuous = false;
  // Env e here is env first_env + e of a data-parallel job of job_envs envs (0: envs), the
  // index its random streams are keyed by; one process holds envs [0, envs) of envs envs.
  int first_env = 0;
  int job_envs = 0;
};

// Plain checkpoint of everything that determines future behaviour (derived outputs excluded).
struct SpreadState {
  int agents = 0;
  int envs = 0;
  int max_cycles = 0;
  double local_ratio = 0.0;
  bool continuous = false;
  std::vector<double> agent_pos;     // [E, N, 2] interleaved xy
  std::vector<double> agent_vel;     // [E, N, 2]
  std::vector<double> landmark_pos;  // [E, N, 2]
  std::vector<int32_t> step_count;   // [E]
  std::vector<uint8_t> ready;        // [E] 1 once reset / set_state
};

// World constants of the spec (section 1).
inline constexpr double kDt = 0.1;
inline constexpr double kVelocityKeep = 0.75;  // 1 - damping
inline constexpr double kContactForce = 100.0;
inline constexpr double kContactMargin = 0.001;
inline constexpr double kAgentSize = 0.15;
inline constexpr double kDistMin = 0.3;  // agent size + agent size
inline constexpr double kSensitivity = 5.0;
inline constexpr int kActions = 5;

// pen = k * softplus(v) with softplus(v) = max(v, 0) + log1p(exp(-|v|)), exactly as the spec,
// with the portable exp and log1p of base/portable_math.h (the same bits on every CPU; glibc's
// differ between its FMA and non-FMA variants), but without calls where the result is known:
// k * exp(v) rounds to exactly 0 for v < kPenUnderflow, and log1p(x) returns x for tiny x
// (v < kLog1pIdentity); both are tested.
double contact_penetration(double v);
// k * exp(v) == +0.0 exactly for every v below this: exp(-739) < 500 * 2^-1074, and
// 0.001 * x rounds to +0 for every x <= 500 * 2^-1074 (exp(v) itself is +0 below -745.2).
inline constexpr double kPenUnderflow = -739.0;
// log1p(x) == x for exp(v) with v below this (x < 2^-57).
inline constexpr double kLog1pIdentity = -40.0;

class SimpleSpread {
 public:
  // Precondition: validate(config) is empty.
  explicit SimpleSpread(const SpreadConfig& config);

  static std::string validate(const SpreadConfig& config);
  // What the constructor allocates for `config` (for the memory estimate before anything opens),
  // and what the state vectors of this env hold now: equal for an env built from `config`.
  static int64_t state_bytes(const SpreadConfig& config);
  int64_t state_bytes() const;

  int agents() const { return n_; }
  int envs() const { return e_; }
  int pairs() const { return n_ * (n_ - 1) / 2; }
  int obs_dim() const { return 6 * n_; }
  int state_dim() const { return 6 * n_ * n_; }
  int max_cycles() const { return max_cycles_; }
  bool continuous() const { return continuous_; }
  double local_ratio() const { return local_ratio_; }
  // Precondition 0 <= r <= 1 (see check_local_ratio). Applies to rewards of later steps.
  void set_local_ratio(double r) { local_ratio_ = r; }
  static std::string check_local_ratio(double r);

  // Counter-based reset: p = -1 + 2u with u = StreamKey::make(seed, stream_id("env.reset"),
  // episode, 0).uniform(first_env + env, entity, axis); entity = agent i, then landmark N + k; axis
  // 0 = x, 1 = y. Velocities and step counters become 0. Outputs of the reset rows are cleared.
  void reset(uint64_t seed, uint64_t episode);
  void reset_rows(int begin, int end, uint64_t seed, uint64_t episode);
  // PettingZoo's reset(seed=s) exactly (SeedSequence + PCG64 + U(-1,1), spec section 8).
  void reset_pettingzoo(int env, uint64_t seed);

  // Overwrite one env's state (arrays of N x 2 interleaved xy). Step counter becomes 0.
  void set_state(int env, const double* agent_pos, const double* agent_vel,
                 const double* landmark_pos);
  void get_state(int env, double* agent_pos, double* agent_vel, double* landmark_pos) const;

  // Stepping. Actions are [E*N] (discrete 0..4) or [E*N*5] (continuous); only rows
  // [begin, end) are read. No checks here: use check_actions / check_can_step first.
  void step(const int32_t* actions) { step_rows(0, e_, actions); }
  void step_rows(int begin, int end, const int32_t* actions);
  void step_continuous(const float* actions) { step_continuous_rows(0, e_, actions); }
  void step_continuous_rows(int begin, int end, const float* actions);

  // "" or a message naming the first bad env and agent.
  std::string check_actions(const int32_t* actions, int begin, int end) const;
  std::string check_continuous_actions(const float* actions, int begin, int end) const;
  // "" or why rows [begin, end) cannot be stepped (never reset, or episode truncated).
  std::string check_can_step(int begin, int end) const;
  std::string check_rows(int begin, int end) const;  // 0 <= begin <= end <= envs

  // Outputs of the last step of each env (zero after reset).
  const double* rewards() const { return rewards_.data(); }                    // [E*N] mixed
  const double* global_reward() const { return global_.data(); }               // [E]   G
  const double* local_reward() const { return local_.data(); }                 // [E*N] C_i
  const int32_t* colliding_pairs() const { return colliding_.data(); }         // [E]
  const double* landmark_nearest_distance() const { return nearest_.data(); }  // [E*N] D_l
  const int32_t* step_count() const { return step_count_.data(); }             // [E]
  const uint8_t* truncated() const { return truncated_.data(); }  // [E] t >= max_cycles
  // Reward of agent i of env e at another local_ratio, from the stored G and C_i.
  double reward_at(int env, int agent, double local_ratio) const {
    return global_[env] * (1.0 - local_ratio) + local_[env * n_ + agent] * local_ratio;
  }

  // Observations: `obs` is the base of the full [E, N, 6N] array (not of row `begin`); rows
  // [begin, end) are written at their own offsets, other rows are untouched.
  void observe_rows(int begin, int end, float* obs) const;
  void observe_f64_rows(int begin, int end, double* obs) const;
  // PettingZoo state(): all agents' observations concatenated, [E, 6N^2] (same bytes as obs).
  void state_rows(int begin, int end, float* state) const { observe_rows(begin, end, state); }
  void positions_rows(int begin, int end, float* pos) const;   // [E, N, 2]
  void velocities_rows(int begin, int end, float* vel) const;  // [E, N, 2]
  void landmarks_rows(int begin, int end, float* lm) const;    // [E, N, 2]

  // Raw SoA state, index e*N + i.
  const double* agent_x() const { return px_.data(); }
  const double* agent_y() const { return py_.data(); }
  const double* agent_vx() const { return vx_.data(); }
  const double* agent_vy() const { return vy_.data(); }
  const double* landmark_x() const { return lx_.data(); }
  const double* landmark_y() const { return ly_.data(); }

  SpreadState save_state() const;
  // "" or why the state does not fit this env (shape mismatch); on success replaces everything
  // and recomputes the post-step outputs as zero.
  std::string load_state(const SpreadState& state);

 private:
  // Views of the arrays for the dispatched loops (step_kernels.h).
  kernels::StepArrays step_arrays();
  kernels::ObserveArrays observe_arrays() const;
  void clear_outputs(int begin, int end);

  int n_;
  int e_;
  int first_env_;
  int max_cycles_;
  double local_ratio_;
  bool continuous_;
  std::vector<double> px_, py_, vx_, vy_, lx_, ly_;
  std::vector<double> rewards_, global_, local_, nearest_;
  std::vector<int32_t> colliding_, step_count_;
  std::vector<uint8_t> truncated_, ready_;
};

}  // namespace mf::env
