#include "operators/env/simple_spread.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <type_traits>

#include "base/counter_rng.h"
#include "base/portable_math.h"
#include "operators/env/pettingzoo_rng.h"

namespace mf::env {
namespace {

std::string env_agent(int e, int i) {
  return "env " + std::to_string(e) + " agent " + std::to_string(i);
}

}  // namespace

double contact_penetration(double v) {
  if (v < kPenUnderflow) return kContactMargin * 0.0;
  if (v < kLog1pIdentity) return kContactMargin * (0.0 + pmath::exp(v));
  return kContactMargin * (std::max(v, 0.0) + pmath::log1p(pmath::exp(-std::abs(v))));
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

kernels::StepArrays SimpleSpread::step_arrays() {
  return {n_,
          max_cycles_,
          local_ratio_,
          px_.data(),
          py_.data(),
          vx_.data(),
          vy_.data(),
          lx_.data(),
          ly_.data(),
          rewards_.data(),
          global_.data(),
          local_.data(),
          nearest_.data(),
          colliding_.data(),
          step_count_.data(),
          truncated_.data()};
}

kernels::ObserveArrays SimpleSpread::observe_arrays() const {
  return {n_, px_.data(), py_.data(), vx_.data(), vy_.data(), lx_.data(), ly_.data()};
}

void SimpleSpread::step_rows(int begin, int end, const int32_t* actions) {
  kernels::step_discrete(step_arrays(), begin, end, actions);
}

void SimpleSpread::step_continuous_rows(int begin, int end, const float* actions) {
  kernels::step_continuous(step_arrays(), begin, end, actions);
}

void SimpleSpread::observe_rows(int begin, int end, float* obs) const {
  kernels::observe(observe_arrays(), begin, end, obs);
}

void SimpleSpread::observe_f64_rows(int begin, int end, double* obs) const {
  kernels::observe(observe_arrays(), begin, end, obs);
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
