// Address independence of the RL/PPO numerics: the same computation on inputs (and buffers) at
// different addresses must give the same bits. Inputs are copied to every float offset 0..15 of a
// 64-byte-aligned buffer; whole trainers are built after junk allocations of different sizes so
// that every std::vector inside them lands elsewhere (and at another offset modulo 64).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <memory>
#include <vector>

#include "base/counter_rng.h"
#include "operators/nn/tensor.h"
#include "operators/ppo/trainer.h"
#include "operators/rl/advantage_norm.h"
#include "operators/rl/gae.h"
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

ppo::TrainConfig tiny(ppo::CriticKind kind) {
  ppo::TrainConfig c;
  c.ppo.critic = kind;
  c.ppo.epochs = 2;
  c.ppo.minibatches = 2;
  c.envs = 24;
  c.block_envs = 8;
  c.max_cycles = 10;
  c.iterations = 3;
  c.seed = 9;
  return c;
}

struct Outcome {
  std::vector<float> params;
  std::vector<double> numbers;  // training returns, losses, eval returns
};

Outcome run_trainer(const ppo::TrainConfig& c, int junk) {
  Junk before(junk);
  ppo::PpoTrainer t(c);
  Junk between(junk + 1);
  Outcome o;
  for (int64_t i = 0; i < c.iterations; ++i) {
    std::vector<metrics::EpisodeMetrics> eps;
    ppo::IterationStats st = t.iterate(&eps);
    for (const auto& e : eps) o.numbers.push_back(e.raw_return);
    o.numbers.push_back(st.actor.policy_loss);
    o.numbers.push_back(st.actor.entropy);
    o.numbers.push_back(st.actor.grad_norm);
    o.numbers.push_back(st.critic.value_loss);
    o.numbers.push_back(st.critic.grad_norm);
  }
  for (const auto& e : t.evaluate(16)) o.numbers.push_back(e.raw_return);
  const auto& a = t.actor().params();
  const auto& cr = t.critic().params();
  o.params.assign(a.values(), a.values() + a.size());
  o.params.insert(o.params.end(), cr.values(), cr.values() + cr.size());
  return o;
}

void expect_same_training(const ppo::TrainConfig& c) {
  const Outcome ref = run_trainer(c, 0);
  for (int junk = 1; junk < 6; ++junk) {
    const Outcome o = run_trainer(c, junk);
    EXPECT_TRUE(same_bits(ref.params, o.params))
        << "junk " << junk << ": max |parameter difference| " << max_abs_diff(ref.params, o.params);
    EXPECT_TRUE(same_bits(ref.numbers, o.numbers))
        << "junk " << junk << ": max |return/loss difference| "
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
  ppo::TrainConfig c = tiny(ppo::CriticKind::kCentralised);
  c.envs = 64;
  c.block_envs = 16;
  c.max_cycles = 25;
  c.iterations = 6;
  c.ppo.epochs = 4;
  c.ppo.minibatches = 4;
  c.seed = 3;
  c.ppo.feature_norm = true;
  expect_same_training(c);
}

TEST(AlignmentInvariance, TrainingWithEveryNormalisationIgnoresTheHeapLayout) {
  ppo::TrainConfig c = tiny(ppo::CriticKind::kCentralised);
  c.ppo.normalize_inputs = true;
  c.ppo.use_value_norm = true;
  c.ppo.use_value_clip = true;
  c.ppo.feature_norm = true;
  expect_same_training(c);
}

TEST(AlignmentInvariance, TrainPpoEvalReturnsIgnoreTheHeapLayout) {
  ppo::TrainConfig c = tiny(ppo::CriticKind::kCentralised);
  c.eval_episodes = 16;
  c.eval_envs = 8;
  std::vector<double> ref;
  for (int junk = 0; junk < 4; ++junk) {
    Junk j(junk * 3);
    ppo::TrainResult r = ppo::train_ppo(c);
    std::vector<double> got;
    for (const auto& e : r.eval) got.push_back(e.raw_return);
    if (junk == 0) {
      ref = got;
      continue;
    }
    EXPECT_TRUE(same_bits(ref, got)) << "junk " << junk;
  }
}

}  // namespace
}  // namespace mf
