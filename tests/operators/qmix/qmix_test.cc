#include "operators/qmix/qmix.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <vector>

#include "tests/operators/nn/param_gradcheck.h"

namespace mf::qmix {
namespace {

QmixConfig small_config() {
  QmixConfig c;
  c.agents = 3;
  c.obs_dim = 4;
  c.actions = 5;
  c.hidden = 16;
  c.layers = 1;
  c.embed = 8;
  c.hypernet_hidden = 12;
  c.block_rows = 4;
  return c;
}

// Deterministic pseudo-random values in [-scale, scale).
std::vector<double> values(size_t n, uint64_t seed, double scale = 1.0) {
  std::vector<double> v(n);
  const auto key = rng::StreamKey::make(seed, 1, 2, 3);
  for (size_t i = 0; i < n; ++i) v[i] = scale * (2.0 * key.uniform(i, 0, 0) - 1.0);
  return v;
}

struct MixerFixture {
  explicit MixerFixture(const QmixConfig& c)
      : config(c), mixer(store, "mixer", c, rng::StreamKey::make(5, 6, 0, 0)) {}
  QmixConfig config;
  nn::ParamStore<double> store;
  Mixer<double> mixer;
};

// dQ_tot / dq_a >= 0 for every agent, on random states and random agent values.
TEST(QmixMixer, IsMonotonicInEveryAgentQ) {
  MixerFixture f(small_config());
  const int B = 64, N = 3, S = f.config.state_dim();
  nn::Tape<double> tape;
  for (uint64_t trial = 0; trial < 5; ++trial) {
    nn::Mat<double> q(B, 1), st(B, S);
    const auto qv = values(static_cast<size_t>(B) * N, 10 + trial, 20.0);
    const auto sv = values(static_cast<size_t>(B) * S, 100 + trial, 3.0);
    std::memcpy(st.data(), sv.data(), sizeof(double) * sv.size());
    tape.reset();
    std::vector<nn::Var> cols;
    for (int a = 0; a < N; ++a) {
      for (int b = 0; b < B; ++b) q(b, 0) = qv[static_cast<size_t>(b * N + a)];
      cols.push_back(tape.leaf(q));
    }
    const nn::Var out = f.mixer.forward(tape, cols, tape.input(st));
    tape.backward(tape.sum(out));
    int positive = 0;
    for (int a = 0; a < N; ++a) {
      const auto g = tape.grad(cols[static_cast<size_t>(a)]);
      for (int b = 0; b < B; ++b) {
        ASSERT_GE(g(b, 0), 0.0) << "agent " << a << " row " << b;
        positive += g(b, 0) > 0;
      }
    }
    EXPECT_GT(positive, B * N / 2);  // not monotonic by being constant
  }
}

// Analytic gradients of every hypernetwork parameter against central differences (double).
TEST(QmixMixer, HypernetworkGradientsMatchFiniteDifferences) {
  MixerFixture f(small_config());
  const int B = 6, N = 3, S = f.config.state_dim();
  nn::Mat<double> st(B, S);
  const auto sv = values(static_cast<size_t>(B) * S, 7, 2.0);
  std::memcpy(st.data(), sv.data(), sizeof(double) * sv.size());
  std::vector<nn::Mat<double>> q(N, nn::Mat<double>(B, 1));
  const auto qv = values(static_cast<size_t>(B) * N, 8, 3.0);
  for (int a = 0; a < N; ++a)
    for (int b = 0; b < B; ++b)
      q[static_cast<size_t>(a)](b, 0) = qv[static_cast<size_t>(b * N + a)];
  // A loss that weights rows differently, so row sums cannot cancel errors.
  nn::Mat<double> w(B, 1);
  for (int b = 0; b < B; ++b) w(b, 0) = 0.5 + b;
  nn::Tape<double> tape;
  auto loss = [&](bool backward) {
    tape.reset();
    std::vector<nn::Var> cols;
    for (int a = 0; a < N; ++a) cols.push_back(tape.input(q[static_cast<size_t>(a)]));
    const nn::Var out = f.mixer.forward(tape, cols, tape.input(st));
    const nn::Var l = tape.sum(tape.mul(tape.mul(out, out), tape.input(w)));
    if (backward) tape.backward(l);
    return tape.scalar(l);
  };
  EXPECT_GT(test::expect_param_gradients_match(f.store, loss, 3), 100);
}

// A filled batch of M transitions for a Qmix of config c.
struct Batch {
  Batch(const QmixConfig& c, int M, uint64_t seed)
      : obs(static_cast<size_t>(M) * c.agents * c.obs_dim),
        next_obs(obs.size()),
        rewards(static_cast<size_t>(M) * c.agents),
        terminated(static_cast<size_t>(M), 0.0f),
        actions(static_cast<size_t>(M) * c.agents) {
    const auto a = values(obs.size(), seed), b = values(obs.size(), seed + 1),
               r = values(rewards.size(), seed + 2);
    for (size_t i = 0; i < obs.size(); ++i) {
      obs[i] = static_cast<float>(a[i]);
      next_obs[i] = static_cast<float>(b[i]);
    }
    for (size_t i = 0; i < rewards.size(); ++i) {
      rewards[i] = static_cast<float>(r[i]);
      actions[i] = static_cast<int32_t>(i % static_cast<size_t>(c.actions));
    }
    view.rows = M;
    view.obs = obs.data();
    view.next_obs = next_obs.data();
    view.actions = actions.data();
    view.rewards = rewards.data();
    view.terminated = terminated.data();
  }
  std::vector<float> obs, next_obs, rewards, terminated;
  std::vector<int32_t> actions;
  BatchView view;
};

TrainStats train_step(Qmix& q, const BatchView& b, bool reverse = false) {
  q.begin_batch(b);
  for (int k = 0; k < q.blocks(); ++k) q.compute_block(reverse ? q.blocks() - 1 - k : k);
  return q.apply();
}

bool same_values(const nn::ParamStore<float>& a, const nn::ParamStore<float>& b) {
  return a.size() == b.size() && std::memcmp(a.values(), b.values(), sizeof(float) * a.size()) == 0;
}

TEST(Qmix, HardTargetCopyIsExactAndOnSchedule) {
  QmixConfig c = small_config();
  c.target_update_every = 3;
  Qmix q(c, 1);
  EXPECT_TRUE(same_values(q.params(), q.target_params()));  // target starts as the online net
  Batch b(c, 10, 3);
  for (int s = 1; s <= 6; ++s) {
    train_step(q, b.view);
    EXPECT_EQ(same_values(q.params(), q.target_params()), s % 3 == 0) << "after step " << s;
  }
  EXPECT_EQ(q.steps(), 6);
}

TEST(Qmix, PolyakMatchesHandComputedValues) {
  QmixConfig c = small_config();
  c.tau = 0.25;
  Qmix q(c, 2);
  Batch b(c, 10, 4);
  train_step(q, b.view);  // online moves away from the target
  std::vector<float> before(q.target_params().values(),
                            q.target_params().values() + q.target_params().size());
  train_step(q, b.view);
  const float* online = q.params().values();
  const float* target = q.target_params().values();
  int moved = 0;
  for (size_t i = 0; i < before.size(); ++i) {
    const float expect = 0.25f * online[i] + (1.0f - 0.25f) * before[i];
    ASSERT_EQ(target[i], expect) << i;
    moved += target[i] != before[i];
  }
  EXPECT_GT(moved, 100);
}

// With gamma 0 the TD target is the team reward: the mean over the batch of its sum (or mean)
// over agents.
TEST(Qmix, TdTargetIsTheTeamReward) {
  for (TeamReward kind : {TeamReward::kSum, TeamReward::kMean}) {
    QmixConfig c = small_config();
    c.gamma = 0.0;
    c.team_reward = kind;
    Qmix q(c, 3);
    Batch b(c, 9, 5);
    const TrainStats s = train_step(q, b.view);
    double expect = 0;
    for (int r = 0; r < 9; ++r) {
      double team = 0;
      for (int i = 0; i < 3; ++i) team += b.rewards[static_cast<size_t>(r * 3 + i)];
      expect += kind == TeamReward::kMean ? team / 3 : team;
    }
    EXPECT_NEAR(s.target, expect / 9, 1e-6);
    EXPECT_GT(s.loss, 0.0);
    EXPECT_EQ(s.transitions, 9);
  }
}

// Blocks write only their own gradient buffer: the order (or thread) they run in cannot change
// a bit; the loss falls when the same batch is fitted repeatedly. Returns the trained learner's
// parameter count.
int64_t expect_block_order_free_and_the_loss_falls(QmixConfig c) {
  c.gamma = 0.0;  // a fixed regression target
  Qmix a(c, 4), b(c, 4);
  Batch batch(c, 18, 6);  // 5 blocks of 4 (the last one of 2)
  double first = 0, last = 0;
  for (int s = 0; s < 60; ++s) {
    const TrainStats sa = train_step(a, batch.view);
    const TrainStats sb = train_step(b, batch.view, /*reverse=*/true);
    EXPECT_EQ(sa.loss, sb.loss);
    if (s == 0) first = sa.loss;
    last = sa.loss;
  }
  EXPECT_TRUE(same_values(a.params(), b.params()));
  EXPECT_LT(last, 0.5 * first);
  return a.params().num_scalars();
}

TEST(Qmix, BlockOrderDoesNotMatterAndTheLossFalls) {
  expect_block_order_free_and_the_loss_falls(small_config());
}

TEST(Qmix, SaveLoadRoundTripsExactly) {
  QmixConfig c = small_config();
  c.target_update_every = 2;
  Qmix a(c, 5);
  Batch batch(c, 8, 7);
  train_step(a, batch.view);
  StateDict d;
  a.save_state(d);
  Qmix b(c, 99);  // other init
  ASSERT_TRUE(b.load_state(d).ok());
  EXPECT_TRUE(same_values(a.params(), b.params()));
  EXPECT_TRUE(same_values(a.target_params(), b.target_params()));
  EXPECT_EQ(b.steps(), 1);
  train_step(a, batch.view);
  train_step(b, batch.view);
  EXPECT_TRUE(same_values(a.params(), b.params()));                // optimiser moments came along
  EXPECT_TRUE(same_values(a.target_params(), b.target_params()));  // step 2 copied on both
}

TEST(Qmix, RmspropTrainsToo) {
  QmixConfig c = small_config();
  c.optimiser = Optimiser::kRmsprop;
  c.gamma = 0.0;
  Qmix q(c, 6);
  Batch batch(c, 8, 8);
  const double first = train_step(q, batch.view).loss;
  double last = first;
  for (int s = 0; s < 40; ++s) last = train_step(q, batch.view).loss;
  EXPECT_LT(last, first);
}

TEST(Qmix, EpsilonGreedyActing) {
  QmixConfig c = small_config();
  Qmix q(c, 7);
  const int E = 400, N = 3, rows = E * N;
  std::vector<float> obs(static_cast<size_t>(rows) * c.obs_dim);
  const auto v = values(obs.size(), 9);
  for (size_t i = 0; i < obs.size(); ++i) obs[i] = static_cast<float>(v[i]);
  std::vector<float> in(static_cast<size_t>(rows) * c.input_dim());
  q.build_inputs(obs.data(), rows, in.data());
  ActWorkspace ws;
  std::vector<int32_t> greedy(rows), eps(rows), random(rows);
  const auto key = rng::StreamKey::make(1, 2, 3, 4);
  q.act_rows(0, rows, in.data(), 0.0, key, greedy.data(), ws);
  const auto qv = q.q_values(in.data(), rows, ws);
  for (int r = 0; r < rows; ++r)
    for (int a = 0; a < c.actions; ++a) ASSERT_GE(qv(r, greedy[r]), qv(r, a));
  q.act_rows(0, rows, in.data(), 0.3, key, eps.data(), ws);
  q.act_rows(0, rows, in.data(), 1.0, key, random.data(), ws);
  int differ = 0;
  std::vector<int> counts(static_cast<size_t>(c.actions), 0);
  for (int r = 0; r < rows; ++r) {
    differ += eps[r] != greedy[r];
    ++counts[static_cast<size_t>(random[r])];
  }
  // Exploring rows (30%) pick a non-greedy action 4 times in 5: about 24% differ.
  EXPECT_NEAR(differ / static_cast<double>(rows), 0.24, 0.04);
  for (int n : counts) EXPECT_NEAR(n / static_cast<double>(rows), 0.2, 0.04);
  // Acting on a sub-range gives the same actions as on the whole batch.
  std::vector<int32_t> part(rows, -1);
  q.act_rows(300, 900, in.data(), 0.3, key, part.data(), ws);
  for (int r = 300; r < 900; ++r) ASSERT_EQ(part[r], eps[r]);
}

// ---- recurrent (GRU) agents ----------------------------------------------------------------

QmixConfig gru_config() {
  QmixConfig c = small_config();
  c.recurrent = true;
  c.block_episodes = 2;
  return c;
}

// B whole episodes of T steps, time-major as rl::EpisodeBatch lays them out.
struct EpisodeData {
  EpisodeData(const QmixConfig& c, int T, int B, uint64_t seed)
      : obs(static_cast<size_t>(T + 1) * B * c.agents * c.obs_dim),
        rewards(static_cast<size_t>(T) * B * c.agents),
        terminated(static_cast<size_t>(T) * B, 0.0f),
        actions(static_cast<size_t>(T) * B * c.agents) {
    const auto o = values(obs.size(), seed), r = values(rewards.size(), seed + 1);
    for (size_t i = 0; i < obs.size(); ++i) obs[i] = static_cast<float>(o[i]);
    for (size_t i = 0; i < rewards.size(); ++i) {
      rewards[i] = static_cast<float>(r[i]);
      actions[i] = static_cast<int32_t>((i * 7) % static_cast<size_t>(c.actions));
    }
    view.rows = T * B;
    view.steps = T;
    view.episodes = B;
    view.obs = obs.data();
    view.next_obs = obs.data() + static_cast<size_t>(B) * c.agents * c.obs_dim;
    view.actions = actions.data();
    view.rewards = rewards.data();
    view.terminated = terminated.data();
  }
  std::vector<float> obs, rewards, terminated;
  std::vector<int32_t> actions;
  BatchView view;
};

TEST(QmixRecurrent, HiddenStateStartsAtZeroAndCarriesMemory) {
  const QmixConfig c = gru_config();
  Qmix q(c, 11);
  const int rows = 6;  // 2 envs x 3 agents
  std::vector<float> a(static_cast<size_t>(rows) * c.obs_dim), b(a.size());
  const auto va = values(a.size(), 1), vb = values(b.size(), 2);
  for (size_t i = 0; i < a.size(); ++i) {
    a[i] = static_cast<float>(va[i]);
    b[i] = static_cast<float>(vb[i]);
  }
  std::vector<float> ia(static_cast<size_t>(rows) * c.input_dim()), ib(ia.size());
  q.build_inputs(a.data(), rows, ia.data());
  q.build_inputs(b.data(), rows, ib.data());
  ActWorkspace ws;
  const int n = rows * c.actions;
  auto copy = [n](nn::CMatMap<float> m) { return std::vector<float>(m.data(), m.data() + n); };
  std::vector<float> zero(static_cast<size_t>(rows) * c.hidden, 0.0f), h_a(zero), h_b(zero);
  // No state is the zero state (an episode's first step).
  EXPECT_EQ(copy(q.q_values(ia.data(), rows, ws)),
            copy(q.q_values(ia.data(), rows, ws, zero.data(), nullptr)));
  // Memory: input b after a gives other values than b after b.
  (void)q.q_values(ia.data(), rows, ws, h_a.data(), h_a.data());  // h_a: the state after a
  (void)q.q_values(ib.data(), rows, ws, h_b.data(), h_b.data());  // h_b: the state after b
  EXPECT_NE(h_a, zero);
  const auto q_ba = copy(q.q_values(ib.data(), rows, ws, h_a.data(), nullptr));
  const auto q_bb = copy(q.q_values(ib.data(), rows, ws, h_b.data(), nullptr));
  int differ = 0;
  for (int k = 0; k < n; ++k)
    differ += q_ba[static_cast<size_t>(k)] != q_bb[static_cast<size_t>(k)];
  EXPECT_GT(differ, n / 2);
}

TEST(QmixRecurrent, BlockOrderDoesNotMatterAndTheLossFalls) {
  QmixConfig c = gru_config();
  c.gamma = 0.0;
  Qmix a(c, 12), b(c, 12);
  EpisodeData data(c, 5, 5, 21);  // 3 blocks of 2, 2 and 1 episodes
  double first = 0, last = 0;
  for (int s = 0; s < 40; ++s) {
    const TrainStats sa = train_step(a, data.view);
    const TrainStats sb = train_step(b, data.view, /*reverse=*/true);
    ASSERT_EQ(sa.loss, sb.loss);
    ASSERT_EQ(sa.transitions, 25);
    if (s == 0) first = sa.loss;
    last = sa.loss;
  }
  EXPECT_TRUE(same_values(a.params(), b.params()));
  EXPECT_LT(last, 0.5 * first);
}

// With gamma 0 the TD targets are the team rewards of every (step, episode).
TEST(QmixRecurrent, TdTargetIsTheTeamRewardOfEveryStep) {
  QmixConfig c = gru_config();
  c.gamma = 0.0;
  Qmix q(c, 13);
  EpisodeData data(c, 4, 3, 22);
  const TrainStats s = train_step(q, data.view);
  double expect = 0;
  for (float r : data.rewards) expect += r;
  EXPECT_NEAR(s.target, expect / 12, 1e-6);  // sum over agents, mean over 4 x 3 transitions
}

TEST(QmixRecurrent, SaveLoadRoundTripsTheCell) {
  const QmixConfig c = gru_config();
  Qmix a(c, 14);
  EpisodeData data(c, 3, 4, 23);
  train_step(a, data.view);
  StateDict d;
  a.save_state(d);
  EXPECT_TRUE(d.tensors.count("params/agent.gru.wh"));
  Qmix b(c, 15);
  ASSERT_TRUE(b.load_state(d).ok());
  train_step(a, data.view);
  train_step(b, data.view);
  EXPECT_TRUE(same_values(a.params(), b.params()));
}

TEST(Qmix, EpsilonFollowsItsSchedule) {
  const EpsilonSchedule e{1.0, 0.05, 50000};
  EXPECT_DOUBLE_EQ(e.at(0), 1.0);
  EXPECT_DOUBLE_EQ(e.at(25000), 0.525);
  EXPECT_NEAR(e.at(50000), 0.05, 1e-12);
  EXPECT_EQ(e.at(10000000), e.at(50000));  // stays at the final value
  EXPECT_LT(e.at(30000), e.at(20000));
}

TEST(Qmix, ConfigCheckNamesTheProblem) {
  QmixConfig c = small_config();
  EXPECT_EQ(c.check(), "");
  c.hypernet_layers = 3;
  EXPECT_NE(c.check().find("hypernet_layers"), std::string::npos);
  c = small_config();
  c.target_update_every = 0;
  EXPECT_NE(c.check().find("target_update_every"), std::string::npos);
}

// Validation's memory estimate: bytes_for is what a built learner holds (online and target stores,
// the optimiser) and what its save_state copies, for each agent, mixer and optimiser variant.
TEST(QmixMemory, BytesForIsWhatTheLearnerHolds) {
  for (int variant = 0; variant < 4; ++variant) {
    QmixConfig c = small_config();
    c.recurrent = variant % 2 == 1;
    c.hypernet_layers = variant < 2 ? 2 : 1;
    c.optimiser = variant < 2 ? Optimiser::kAdam : Optimiser::kRmsprop;
    c.layers = variant + 1;
    Qmix q(c, 1);
    EXPECT_EQ(Qmix::bytes_for(c).held, q.allocated_bytes()) << "variant " << variant;
    StateDict d;
    q.save_state(d);
    EXPECT_EQ(Qmix::bytes_for(c).saved, d.tensor_bytes()) << "variant " << variant;
    EXPECT_EQ(q.allocated_bytes(),
              static_cast<int64_t>(4 * q.params().size() * (variant < 2 ? 6 : 5)));
  }
}

// ---- the entity agent (QmixConfig::entities) -------------------------------------------------

// small_config's 4-wide observation as two entities (velocity, position) for the entity agent.
QmixConfig entity_config() {
  QmixConfig c = small_config();
  gacrl::EntityTrunk t;
  t.layout.obs_width = c.obs_dim;
  t.layout.types = 4;
  t.layout.segments = {{0, 1, 0}, {2, 1, 1}};
  t.encoder.types = 4;
  t.encoder.hidden = 8;
  t.encoder.layers = 2;
  t.encoder.latent = 6;
  t.encoder.vae = false;
  c.entities = t;
  return c;
}

// The entity agent's blocks are as independent as the MLP's and its loss falls on a fixed batch.
TEST(QmixEntity, BlockOrderDoesNotMatterAndTheLossFalls) {
  const QmixConfig c = entity_config();
  const int64_t scalars = expect_block_order_free_and_the_loss_falls(c);
  // The encoder's parameters (6 -> 8 -> 8 per entity, mu 8 -> 6) join the MLP's, whose first
  // layer reads mu and the id (6 + 3 inputs) instead of [obs, id] (4 + 3).
  const int64_t encoder = (6 * 8 + 8) + (8 * 8 + 8) + (8 * 6 + 6);
  EXPECT_EQ(scalars, Qmix(small_config(), 4).params().num_scalars() + 2 * c.hidden + encoder);
}

TEST(QmixEntity, SaveLoadRoundTripsAndTheMemoryEstimateHolds) {
  QmixConfig c = entity_config();
  Qmix a(c, 5);
  Batch batch(c, 8, 7);
  train_step(a, batch.view);
  StateDict d;
  a.save_state(d);
  EXPECT_EQ(Qmix::bytes_for(c).held, a.allocated_bytes());
  EXPECT_EQ(Qmix::bytes_for(c).saved, d.tensor_bytes());
  Qmix b(c, 99);
  ASSERT_TRUE(b.load_state(d).ok());
  EXPECT_TRUE(same_values(a.params(), b.params()));
  train_step(a, batch.view);
  train_step(b, batch.view);
  EXPECT_TRUE(same_values(a.params(), b.params()));
  // Q values of acting read the encoder: an entity that moves changes them.
  std::vector<float> in(static_cast<size_t>(6) * c.input_dim());
  a.build_inputs(batch.obs.data(), 6, in.data());
  std::vector<float> moved = in;
  moved[2] += 0.5f;  // row 0's position
  ActWorkspace w1, w2;
  const auto q0 = a.q_values(in.data(), 6, w1);
  const auto q1 = a.q_values(moved.data(), 6, w2);
  EXPECT_GT((q0 - q1).cwiseAbs().maxCoeff(), 1e-6f);
}

TEST(QmixEntity, ConfigRefusesARecurrentAgentAndAnUnfitLayout) {
  QmixConfig c = entity_config();
  EXPECT_EQ(c.check(), "");
  c.recurrent = true;
  EXPECT_NE(c.check().find("MLP agent"), std::string::npos) << c.check();
  c = entity_config();
  c.entities->layout.segments.push_back({4, 1, 2});  // past the 4-wide row
  EXPECT_NE(c.check().find("does not fit"), std::string::npos) << c.check();
}

}  // namespace
}  // namespace mf::qmix
