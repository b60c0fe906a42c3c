#include "operators/gacrl/actor_learner.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <vector>

namespace mf::gacrl {
namespace {

ActorConfig config(int N) {
  ActorConfig c;
  c.layout.obs_width = 4 + 2 * N + 4 * (N - 1);
  c.layout.segments = {{0, 1, 0}, {2, 1, 1}, {4, N, 2}, {4 + 2 * N, N - 1, 3}};
  c.policy.encoder.hidden = 16;
  c.policy.encoder.latent = 8;
  c.policy.message_dim = 8;
  c.policy.hidden = 16;
  c.epochs = 1;
  c.minibatches = 1;
  c.lr = 3e-3;
  return c;
}

// A rollout of T steps x E envs x N agents acted by the learner itself.
struct Rollout {
  Rollout(ActorLearner& a, int T, int E, int N, uint64_t seed)
      : obs(static_cast<size_t>(T) * E * N * a.config().layout.obs_width),
        actions(static_cast<size_t>(T) * E * N),
        log_probs(actions.size()),
        advantages(actions.size(), 0.0f) {
    const int w = a.config().layout.obs_width;
    const auto key = rng::StreamKey::make(seed, 1, 0, 0);
    for (size_t k = 0; k < obs.size(); ++k)
      obs[k] = static_cast<float>(1.6 * key.uniform(k, 0, 0) - 0.8);  // positions within range
    for (int t = 0; t < T; ++t) {
      const size_t base = static_cast<size_t>(t) * E * N;
      a.act(obs.data() + base * w, E, N, t, 1.0, messages, rng::StreamKey::make(seed, 2, 0, t),
            false, actions.data() + base, log_probs.data() + base);
    }
    view.steps = T;
    view.envs = E;
    view.agents = N;
    view.obs = obs.data();
    view.actions = actions.data();
    view.log_probs = log_probs.data();
    view.advantages = advantages.data();
  }
  rng::StreamKey messages = rng::StreamKey::make(9, 9, 0, 0);
  std::vector<float> obs;
  std::vector<int32_t> actions;
  std::vector<float> log_probs, advantages;
  RolloutView view;
};

// The update recomputes each row's messages with the noise it had when acting: on the first
// minibatch of the first epoch the policy is unchanged, so every ratio is exactly 1.
TEST(GacrlActorLearner, TheFirstMinibatchSeesExactlyTheActingPolicy) {
  ActorLearner a(config(3), 1);
  Rollout r(a, 4, 5, 3, 2);
  const ActorStats s = a.train(r.view, 1.0, r.messages, 3, 0);
  EXPECT_EQ(s.minibatches, 1);
  // Equal up to the float rounding of batching rows differently (the GEMM's row blocks).
  EXPECT_LT(std::abs(s.approx_kl), 1e-6);
  // Other message noise in the update would not reproduce the acting policy.
  ActorLearner b(config(3), 1);
  Rollout rb(b, 4, 5, 3, 2);
  const ActorStats sb = b.train(rb.view, 1.0, rng::StreamKey::make(1, 1, 1, 1), 3, 0);
  std::printf(
      "approx_kl of the first minibatch: %.3g with the acting noise, %.3g with other noise\n",
      s.approx_kl, sb.approx_kl);
  EXPECT_GT(std::abs(sb.approx_kl), 1000 * std::abs(s.approx_kl) + 1e-5);
}

// A positive advantage on one action everywhere makes that action more likely; with lr 0
// nothing changes.
TEST(GacrlActorLearner, FollowsTheAdvantageAndNotAtLearningRateZero) {
  for (double lr : {3e-3, 0.0}) {
    ActorConfig c = config(3);
    c.lr = lr;
    c.epochs = 4;
    c.minibatches = 2;
    ActorLearner a(c, 4);
    Rollout r(a, 4, 6, 3, 5);
    for (size_t k = 0; k < r.actions.size(); ++k)
      r.advantages[k] = r.actions[k] == 2 ? 1.0f : -0.25f;
    const std::vector<float> before(a.params().values(), a.params().values() + a.params().size());
    double share_before = 0, share_after = 0;
    for (int round = 0; round < 6; ++round) {
      Rollout fresh(a, 4, 6, 3, 100 + round);
      int twos = 0;
      for (int32_t x : fresh.actions) twos += x == 2;
      if (round == 0) share_before = twos / static_cast<double>(fresh.actions.size());
      share_after = twos / static_cast<double>(fresh.actions.size());
      for (size_t k = 0; k < fresh.actions.size(); ++k)
        fresh.advantages[k] = fresh.actions[k] == 2 ? 1.0f : -0.25f;
      a.train(fresh.view, 1.0, fresh.messages, 7, static_cast<uint64_t>(round));
    }
    if (lr > 0) {
      EXPECT_GT(share_after, share_before + 0.2) << share_before << " -> " << share_after;
    } else {
      EXPECT_EQ(std::memcmp(before.data(), a.params().values(), sizeof(float) * before.size()), 0);
    }
  }
}

TEST(GacrlActorLearner, StateRoundTrips) {
  ActorLearner a(config(3), 6), b(config(3), 7);
  Rollout r(a, 2, 3, 3, 8);
  a.train(r.view, 1.0, r.messages, 1, 0);
  StateDict d;
  a.save_state(d);
  ASSERT_TRUE(b.load_state(d).ok());
  a.train(r.view, 1.0, r.messages, 1, 1);
  b.train(r.view, 1.0, r.messages, 1, 1);
  EXPECT_EQ(
      std::memcmp(a.params().values(), b.params().values(), sizeof(float) * a.params().size()), 0);
}

// Validation's memory estimate: bytes_for is what a built actor holds (parameters, gradients,
// Adam moments) and what its save_state copies, for each aggregation and round count.
TEST(ActorLearner, BytesForIsWhatItHolds) {
  for (int variant = 0; variant < 3; ++variant) {
    ActorConfig c = config(3);
    c.policy.aggregate = variant == 1 ? Aggregate::kAttention : Aggregate::kMean;
    c.policy.rounds = variant + 1;
    c.policy.encoder.layers = 3 - variant;
    c.policy.symbols = 5 + variant;
    ActorLearner a(c, 1);
    EXPECT_EQ(ActorLearner::bytes_for(c).held, a.allocated_bytes()) << "variant " << variant;
    StateDict d;
    a.save_state(d);
    EXPECT_EQ(ActorLearner::bytes_for(c).saved, d.tensor_bytes()) << "variant " << variant;
    EXPECT_EQ(a.allocated_bytes(), static_cast<int64_t>(16 * a.params().size()));
  }
}

}  // namespace
}  // namespace mf::gacrl
