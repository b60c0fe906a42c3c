// Address independence of the RL/PPO numerics: the same computation on inputs (and buffers) at
// different addresses must give the same bits. Inputs are copied to every float offset 0..15 of a
// 64-byte-aligned buffer; PPO actors, critics, rollout buffers and environments are built after
// junk allocations of different sizes so that every std::vector inside them lands elsewhere (and
// at another offset modulo 64), then trained as a pipeline trains them.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <memory>
#include <vector>

#include "base/counter_rng.h"
#include "operators/env/simple_spread.h"
#include "operators/nn/tensor.h"
#include "operators/ppo/actor.h"
#include "operators/ppo/critic.h"
#include "operators/ppo/inputs.h"
#include "operators/rl/advantage_norm.h"
#include "operators/rl/gae.h"
#include "operators/rl/rollout_buffer.h"
#include "operators/rl/running_norm.h"

namespace mf {
namespace {

constexpr int kOffsets = 16;  // floats in a 64-byte line

// Junk that stays alive while a computation runs: `k` blocks of sizes that depend on k, some
// freed again, so that later allocations land at different addresses and alignments.
struct Junk {
  explicit Junk(int k) {
    for (int i = 0; i < 3 * k + 1; ++i)
      blocks.push_back(std::make_unique<char[]>(16 * i + 8 * k + 4));
    for (size_t i = 0; i < blocks.size(); i += 2) blocks[i].reset();
    for (auto& b : blocks)
      if (b) b[0] = static_cast<char>(k);
  }
  std::vector<std::unique_ptr<char[]>> blocks;
};

// A copy of `src` placed `offset` floats after a 64-byte boundary.
template <class T>
class Shifted {
 public:
  Shifted(const std::vector<T>& src, int offset) : storage_(src.size() + kOffsets) {
    ptr_ = storage_.data() + offset;
    std::copy(src.begin(), src.end(), ptr_);
  }
  T* data() { return ptr_; }

 private:
  std::vector<T, Eigen::aligned_allocator<T>> storage_;
  T* ptr_ = nullptr;
};

std::vector<float> random_floats(size_t n, uint64_t seed, double lo, double hi) {
  auto key = rng::StreamKey::make(seed, rng::stream_id("test.align"), 0, 0);
  std::vector<float> v(n);
  for (size_t i = 0; i < n; ++i) v[i] = static_cast<float>(lo + (hi - lo) * key.uniform(i, 0, 0));
  return v;
}

template <class T>
bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0;
}

template <class T>
double max_abs_diff(const std::vector<T>& a, const std::vector<T>& b) {
  if (a.size() != b.size()) return INFINITY;
  double m = 0;
  for (size_t i = 0; i < a.size(); ++i)
    m = std::max(m, std::abs(static_cast<double>(a[i]) - static_cast<double>(b[i])));
  return m;
}

// ---------------------------------------------------------------- rl

TEST(AlignmentInvariance, GaeIgnoresTheBufferOffset) {
  const int steps = 25, rows = 39;
  const size_t n = static_cast<size_t>(steps) * rows;
  const auto rewards = random_floats(n, 3, -1.0, 0.5);
  const auto values = random_floats(n, 4, -2.0, 2.0);
  const auto trunc_values = random_floats(n, 5, -2.0, 2.0);
  const auto last = random_floats(rows, 6, -2.0, 2.0);
  std::vector<uint8_t> term(n / 3, 0), trunc(n / 3, 0);
  for (size_t i = 0; i < term.size(); ++i) {
    term[i] = i % 17 == 3;
    trunc[i] = i % 29 == 5;
  }
  std::vector<float> ref;
  for (int k = 0; k < kOffsets; ++k) {
    Shifted<float> r(rewards, k), v(values, (k + 3) % kOffsets),
        tv(trunc_values, (k + 7) % kOffsets), lv(last, (k + 11) % kOffsets);
    Shifted<float> adv(std::vector<float>(n), (k + 5) % kOffsets), ret(std::vector<float>(n), k);
    rl::GaeInput in;
    in.steps = steps;
    in.rows = rows;
    in.rows_per_flag = 3;
    in.rewards = r.data();
    in.values = v.data();
    in.truncation_values = tv.data();
    in.last_values = lv.data();
    in.terminated = term.data();
    in.truncated = trunc.data();
    rl::compute_gae(in, 0.99f, 0.95f, adv.data(), ret.data());
    std::vector<float> got(adv.data(), adv.data() + n);
    got.insert(got.end(), ret.data(), ret.data() + n);
    rl::compute_discounted_returns(in, 0.99f, ret.data());
    got.insert(got.end(), ret.data(), ret.data() + n);
    if (k == 0) {
      ref = got;
      continue;
    }
    EXPECT_TRUE(same_bits(ref, got)) << "offset " << k;
  }
}

TEST(AlignmentInvariance, AdvantageNormalisationIgnoresTheBufferOffset) {
  const int n = 1003;
  const auto adv = random_floats(n, 1, -3.0, 5.0);
  std::vector<float> ref;
  rl::AdvantageNormStats ref_stats;
  for (int k = 0; k < kOffsets; ++k) {
    Shifted<float> a(adv, k);
    rl::AdvantageNormStats s = rl::normalize_advantages(a.data(), n, 1e-8f);
    std::vector<float> out(a.data(), a.data() + n);
    Shifted<float> b(adv, k);
    rl::normalize_advantages_per_agent(b.data(), n - 1, 3, 1e-8f, nullptr);
    out.insert(out.end(), b.data(), b.data() + n - 1);
    if (k == 0) {
      ref = out;
      ref_stats = s;
      continue;
    }
    EXPECT_TRUE(same_bits(ref, out)) << "offset " << k;
    EXPECT_EQ(ref_stats.mean, s.mean);
    EXPECT_EQ(ref_stats.stddev, s.stddev);
  }
}

TEST(AlignmentInvariance, RunningNormStatisticsIgnoreTheBufferOffset) {
  const int dim = 7, rows = 301;
  const auto x = random_floats(static_cast<size_t>(dim) * rows, 2, -4.0, 9.0);
  std::vector<float> ref;
  for (int k = 0; k < kOffsets; ++k) {
    Junk junk(k);
    rl::RunningNorm norm(dim, rl::RunningNormOptions::obs_norm());
    Shifted<float> a(x, k);
    norm.update(a.data(), rows);
    norm.update(a.data() + dim, rows - 1);
    Shifted<float> out(std::vector<float>(x.size()), (k * 5) % kOffsets);
    norm.normalize(a.data(), out.data(), rows);
    std::vector<float> got(out.data(), out.data() + x.size());
    rl::RunningNorm vn(1, rl::RunningNormOptions::value_norm());
    vn.update(a.data(), static_cast<int64_t>(x.size()));
    vn.normalize(a.data(), out.data(), 64);
    got.insert(got.end(), out.data(), out.data() + 64);
    if (k == 0) {
      ref = got;
      continue;
    }
    EXPECT_TRUE(same_bits(ref, got)) << "offset " << k;
  }
}

// ---------------------------------------------------------------- ppo

// PPO training through the actor / critic units, as a pipeline drives them: `updates` rollouts
// of simple_spread (all envs reset together, `steps` steps, actions sampled from the stream
// (seed, "test.align.act", update, step), truncation bootstrapped from the critic), each followed
// by GAE and one PPO update of both networks; then greedy actions on the first inputs of the last
// rollout. Junk allocated before, between and after the objects moves every std::vector inside.
struct UnitRun {
  ppo::PpoConfig ppo;
  int envs = 24;
  int steps = 10;
  int updates = 3;
  uint64_t seed = 9;
};

UnitRun tiny(ppo::CriticKind kind) {
  UnitRun u;
  u.ppo.critic = kind;
  u.ppo.epochs = 2;
  u.ppo.minibatches = 2;
  return u;
}

struct Outcome {
  std::vector<float> params;
  std::vector<double> numbers;  // rollout rewards and advantages, losses, greedy actions
};

Outcome train_units(const UnitRun& u, int junk) {
  const ppo::TaskShape shape;  // N = 3, 18-float observations, 5 actions
  const int rows = u.envs * shape.agents;
  Junk before(junk);
  ppo::PpoActor actor(u.ppo, shape, u.seed);
  Junk between(junk + 1);
  ppo::PpoCritic critic(u.ppo, shape, u.seed);
  env::SimpleSpread env(env::SpreadConfig{shape.agents, u.envs, u.steps, 0.5, false});
  rl::RolloutBuffer buffer(
      rl::RolloutConfig{u.steps, u.envs, shape.agents, actor.input_dim(), 0, critic.input_dim()});
  Junk after(junk + 2);
  std::vector<float> obs(static_cast<size_t>(rows) * shape.obs_dim);
  std::vector<float> post_critic(static_cast<size_t>(rows) * critic.input_dim());
  nn::Workspace<float> actor_ws, critic_ws;
  Outcome o;
  for (int up = 0; up < u.updates; ++up) {
    const uint64_t update = static_cast<uint64_t>(up);
    env.reset(u.seed, update);
    buffer.clear();
    for (int t = 0; t < u.steps; ++t) {
      const rng::StreamKey key = rng::StreamKey::make(u.seed, rng::stream_id("test.align.act"),
                                                      update, static_cast<uint64_t>(t));
      env.observe_rows(0, u.envs, obs.data());
      ppo::build_actor_input_rows(u.ppo, shape, 0, u.envs, obs.data(), buffer.obs(t));
      ppo::build_critic_input_rows(u.ppo, shape, 0, u.envs, obs.data(), buffer.critic_input(t));
      actor.act_rows(0, rows, buffer.obs(t), key, false, buffer.actions(t), buffer.log_probs(t),
                     actor_ws);
      critic.values_rows(0, rows, buffer.critic_input(t), buffer.values(t), critic_ws);
      env.step(buffer.actions(t));
      for (int k = 0; k < rows; ++k) buffer.rewards(t)[k] = static_cast<float>(env.rewards()[k]);
      bool any_truncated = false;
      for (int e = 0; e < u.envs; ++e) {
        buffer.terminated(t)[e] = 0;
        buffer.truncated(t)[e] = env.truncated()[e];
        any_truncated |= env.truncated()[e] != 0;
      }
      float* trunc_values = buffer.truncation_values(t);
      if (any_truncated) {
        env.observe_rows(0, u.envs, obs.data());
        ppo::build_critic_input_rows(u.ppo, shape, 0, u.envs, obs.data(), post_critic.data());
        critic.values_rows(0, rows, post_critic.data(), trunc_values, critic_ws);
      } else {
        std::fill(trunc_values, trunc_values + rows, 0.0f);
      }
      actor.observe_inputs(buffer.obs(t), rows);
      critic.observe_inputs(buffer.critic_input(t), rows);
      buffer.commit_step();
    }
    std::fill(buffer.last_values(), buffer.last_values() + rows, 0.0f);
    buffer.compute_advantages(static_cast<float>(u.ppo.gamma), static_cast<float>(u.ppo.gae_lambda),
                              critic.value_norm());
    if (u.ppo.normalize_advantages) buffer.normalize_advantages();
    const ppo::ActorStats a = actor.train(buffer, u.seed, update);
    const ppo::CriticStats c = critic.train(buffer, u.seed, update);
    actor.commit_input_stats();
    critic.commit_input_stats();
    for (int t = 0; t < u.steps; ++t)
      o.numbers.insert(o.numbers.end(), buffer.rewards(t), buffer.rewards(t) + rows);
    o.numbers.insert(o.numbers.end(), buffer.advantages(), buffer.advantages() + buffer.samples());
    o.numbers.insert(o.numbers.end(),
                     {a.policy_loss, a.entropy, a.grad_norm, c.value_loss, c.grad_norm});
  }
  std::vector<int32_t> greedy(static_cast<size_t>(rows));
  actor.act_rows(0, rows, buffer.obs(0), rng::StreamKey{}, true, greedy.data(), nullptr, actor_ws);
  o.numbers.insert(o.numbers.end(), greedy.begin(), greedy.end());
  o.params.assign(actor.params().values(), actor.params().values() + actor.params().size());
  o.params.insert(o.params.end(), critic.params().values(),
                  critic.params().values() + critic.params().size());
  return o;
}

void expect_same_training(const UnitRun& u) {
  const Outcome ref = train_units(u, 0);
  for (int junk = 1; junk < 6; ++junk) {
    const Outcome o = train_units(u, junk);
    EXPECT_TRUE(same_bits(ref.params, o.params))
        << "junk " << junk << ": max |parameter difference| " << max_abs_diff(ref.params, o.params);
    EXPECT_TRUE(same_bits(ref.numbers, o.numbers))
        << "junk " << junk << ": max |reward/advantage/loss difference| "
        << max_abs_diff(ref.numbers, o.numbers);
  }
}

TEST(AlignmentInvariance, MappoTrainingIgnoresTheHeapLayout) {
  expect_same_training(tiny(ppo::CriticKind::kCentralised));
}

TEST(AlignmentInvariance, IppoTrainingIgnoresTheHeapLayout) {
  expect_same_training(tiny(ppo::CriticKind::kIndependent));
}

// The LayerNorm input reads the rollout buffer (a std::vector) in place when the running input
// normaliser is off: this failed before LayerNorm::infer stopped using Eigen's row sums.
TEST(AlignmentInvariance, TrainingWithFeatureNormIgnoresTheHeapLayout) {
  UnitRun u = tiny(ppo::CriticKind::kCentralised);
  u.envs = 64;
  u.steps = 25;
  u.updates = 6;
  u.ppo.epochs = 4;
  u.ppo.minibatches = 4;
  u.seed = 3;
  u.ppo.feature_norm = true;
  expect_same_training(u);
}

TEST(AlignmentInvariance, TrainingWithEveryNormalisationIgnoresTheHeapLayout) {
  UnitRun u = tiny(ppo::CriticKind::kCentralised);
  u.ppo.normalize_inputs = true;
  u.ppo.use_value_norm = true;
  u.ppo.use_value_clip = true;
  u.ppo.feature_norm = true;
  expect_same_training(u);
}

// The comparison can fail: another seed trains to other bits.
TEST(AlignmentInvariance, AnotherSeedGivesOtherBits) {
  UnitRun u = tiny(ppo::CriticKind::kCentralised);
  const Outcome a = train_units(u, 0);
  u.seed = 10;
  const Outcome b = train_units(u, 0);
  EXPECT_FALSE(same_bits(a.params, b.params));
  EXPECT_FALSE(same_bits(a.numbers, b.numbers));
}

}  // namespace
}  // namespace mf
