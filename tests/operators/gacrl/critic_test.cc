#include "operators/gacrl/critic.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "operators/gacrl/critic_learner.h"
#include "tests/operators/nn/param_gradcheck.h"
namespace mf::gacrl {
namespace {

EntityLayout spread_layout(int N) {
  EntityLayout l;
  l.obs_width = 4 + 2 * N + 4 * (N - 1);
  l.segments = {{0, 1, 0}, {2, 1, 1}, {4, N, 2}, {4 + 2 * N, N - 1, 3}};
  return l;
}

struct Fixture {
  Fixture() : critic(store, "v", config(), rng::StreamKey::make(2, 3, 0, 0)) {}
  static CriticConfig config() {
    CriticConfig c;
    c.encoder.hidden = 6;
    c.encoder.latent = 4;
    c.embed = 5;
    c.hidden = 7;
    return c;
  }
  // Values of envs x N agents.
  nn::Mat<double> values(const std::vector<float>& obs, int envs, int N) {
    const EntityLayout l = spread_layout(N);
    const int M = l.entities();
    nn::Mat<double> ent(envs * N * M, l.channels());
    build_entities(obs.data(), envs * N, l, ent.data());
    entity_rows(envs * N, M, seg);
    env_rows(envs, N, env);
    nn::Tape<double> tape;
    return tape.value(critic.forward(tape, tape.input(ent), seg, env, envs));
  }
  nn::ParamStore<double> store;
  Critic<double> critic;
  std::vector<int32_t> seg, env;
};

std::vector<float> observations(size_t n, uint64_t seed) {
  std::vector<float> v(n);
  const auto key = rng::StreamKey::make(seed, 5, 0, 0);
  for (size_t i = 0; i < n; ++i) v[i] = static_cast<float>(2.0 * key.uniform(i, 0, 0) - 1.0);
  return v;
}

TEST(GacrlCritic, IsEquivariantToRelabellingAgentsAndSeparatesEnvs) {
  Fixture f;
  const int N = 4, w = spread_layout(N).obs_width;
  const auto obs = observations(2 * N * w, 1);  // 2 envs
  const auto v = f.values(obs, 2, N);
  ASSERT_EQ(v.rows(), 8);
  const int perm[N] = {3, 1, 0, 2};
  std::vector<float> p(obs);
  for (int k = 0; k < N; ++k)
    std::copy_n(obs.begin() + perm[k] * w, w, p.begin() + k * w);  // env 0 relabelled
  const auto vp = f.values(p, 2, N);
  for (int k = 0; k < N; ++k) EXPECT_NEAR(vp(k, 0), v(perm[k], 0), 1e-12);
  for (int k = N; k < 2 * N; ++k) EXPECT_EQ(vp(k, 0), v(k, 0));  // env 1 untouched
}

TEST(GacrlCritic, TheSameWeightsValueAnyTeamSize) {
  Fixture f;
  for (int N : {3, 6, 12}) {
    const auto v =
        f.values(observations(static_cast<size_t>(N) * spread_layout(N).obs_width, 2), 1, N);
    EXPECT_EQ(v.rows(), N);
    EXPECT_TRUE(v.allFinite());
  }
}

TEST(GacrlCritic, GradientsMatchFiniteDifferences) {
  Fixture f;
  const int N = 3, E = 2;
  const EntityLayout l = spread_layout(N);
  const auto obs = observations(static_cast<size_t>(E) * N * l.obs_width, 3);
  const int M = l.entities();
  nn::Mat<double> ent(E * N * M, l.channels());
  build_entities(obs.data(), E * N, l, ent.data());
  entity_rows(E * N, M, f.seg);
  env_rows(E, N, f.env);
  nn::Mat<double> target(E * N, 1);
  for (int k = 0; k < E * N; ++k) target(k, 0) = 0.5 * k - 1.0;
  nn::Tape<double> tape;
  auto loss = [&](bool backward) {
    tape.reset();
    const nn::Var v = f.critic.forward(tape, tape.input(ent), f.seg, f.env, E);
    const nn::Var l2 = tape.mse_loss(v, tape.input(target));
    if (backward) tape.backward(l2);
    return tape.scalar(l2);
  };
  EXPECT_GT(test::expect_param_gradients_match(f.store, loss, 3, {"decoder", "logvar"}), 30);
}

// Validation's memory estimate: bytes_for is what a built critic learner holds and what its
// save_state copies.
TEST(CriticLearner, BytesForIsWhatItHolds) {
  for (int layers = 1; layers <= 3; ++layers) {
    CriticLearnerConfig c;
    c.layout = spread_layout(3);
    c.critic = Fixture::config();
    c.critic.encoder.layers = layers;
    c.critic.embed = 3 + layers;
    CriticLearner l(c, 1);
    EXPECT_EQ(CriticLearner::bytes_for(c).held, l.allocated_bytes()) << "layers " << layers;
    StateDict d;
    l.save_state(d);
    EXPECT_EQ(CriticLearner::bytes_for(c).saved, d.tensor_bytes()) << "layers " << layers;
  }
}

}  // namespace
}  // namespace mf::gacrl
