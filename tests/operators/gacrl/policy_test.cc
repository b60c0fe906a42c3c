#include "operators/gacrl/policy.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "operators/nn/optim.h"
#include "tests/operators/nn/param_gradcheck.h"

namespace mf::gacrl {
namespace {

EntityLayout spread_layout(int N) {
  EntityLayout l;
  l.obs_width = 4 + 2 * N + 4 * (N - 1);
  l.segments = {{0, 1, 0}, {2, 1, 1}, {4, N, 2}, {4 + 2 * N, N - 1, 3}};
  return l;
}

PolicyConfig small(Aggregate aggregate = Aggregate::kMean) {
  PolicyConfig c;
  c.aggregate = aggregate;
  c.encoder.hidden = 6;
  c.encoder.latent = 4;
  c.encoder.decoder_hidden = 5;
  c.symbols = 3;
  c.message_dim = 4;
  c.rounds = 2;
  c.hidden = 7;
  return c;
}

struct Fixture {
  explicit Fixture(int N, Aggregate aggregate = Aggregate::kMean)
      : layout(spread_layout(N)),
        policy(store, "pi", small(aggregate), rng::StreamKey::make(1, 2, 0, 0)) {}
  // Logits (and messages) of one env of N agents at `positions`.
  std::pair<nn::Mat<double>, nn::Mat<double>> run(const std::vector<float>& obs,
                                                  const std::vector<float>& positions,
                                                  const std::vector<uint64_t>& ids,
                                                  bool hard = true) {
    const int N = static_cast<int>(ids.size()), M = layout.entities();
    graph.build(positions.data(), 1, N, 1.5f);
    nn::Mat<double> ent(N * M, layout.channels());
    build_entities(obs.data(), N, layout, ent.data());
    entity_rows(N, M, seg);
    nn::Tape<double> tape;
    const auto f = policy.forward(tape, tape.input(ent), seg, graph, 0.8, hard,
                                  rng::StreamKey::make(3, 4, 5, 6), ids);
    return {tape.value(f.logits), tape.value(f.messages)};
  }
  EntityLayout layout;
  nn::ParamStore<double> store;
  Policy<double> policy;
  RadiusGraph graph;
  std::vector<int32_t> seg;
};

std::vector<float> values(size_t n, uint64_t seed, double scale) {
  std::vector<float> v(n);
  const auto key = rng::StreamKey::make(seed, 9, 0, 0);
  for (size_t i = 0; i < n; ++i)
    v[i] = static_cast<float>(scale * (2.0 * key.uniform(i, 0, 0) - 1.0));
  return v;
}

// Relabelling the agents (observation rows, positions and noise ids together) relabels the
// logits and messages: the policy is permutation-equivariant.
void expect_equivariant(Aggregate aggregate) {
  const int N = 4;
  Fixture f(N, aggregate);
  const auto obs = values(static_cast<size_t>(N) * f.layout.obs_width, 1, 1.0);
  const auto pos = values(2 * N, 2, 0.8);
  const std::vector<uint64_t> ids = {10, 11, 12, 13};
  const auto [logits, messages] = f.run(obs, pos, ids);
  EXPECT_GT(f.graph.edges(), 2);
  const int perm[N] = {2, 0, 3, 1};
  std::vector<float> obs_p(obs.size()), pos_p(pos.size());
  std::vector<uint64_t> ids_p(N);
  for (int k = 0; k < N; ++k) {
    std::copy_n(obs.begin() + perm[k] * f.layout.obs_width, f.layout.obs_width,
                obs_p.begin() + k * f.layout.obs_width);
    pos_p[2 * k] = pos[2 * perm[k]];
    pos_p[2 * k + 1] = pos[2 * perm[k] + 1];
    ids_p[k] = ids[perm[k]];
  }
  const auto [logits_p, messages_p] = f.run(obs_p, pos_p, ids_p);
  for (int k = 0; k < N; ++k) {
    for (int a = 0; a < logits.cols(); ++a) EXPECT_NEAR(logits_p(k, a), logits(perm[k], a), 1e-12);
    EXPECT_EQ(messages_p.row(k), messages.row(perm[k]));
  }
}

TEST(GacrlPolicy, IsEquivariantToRelabellingTheAgents) {
  expect_equivariant(Aggregate::kMean);
}
TEST(GacrlPolicy, WithAttentionIsEquivariantToRelabellingTheAgents) {
  expect_equivariant(Aggregate::kAttention);
}

// An agent hears a neighbour only within the radius: what the other agent observes changes the
// first one's policy when they are close and not when they are apart.
void expect_hears_only_neighbours(Aggregate aggregate) {
  Fixture f(2, aggregate);
  const size_t w = static_cast<size_t>(f.layout.obs_width);
  auto obs = values(2 * w, 3, 1.0);
  const std::vector<uint64_t> ids = {0, 1};
  auto other = obs;
  for (size_t k = w; k < 2 * w; ++k) other[k] = -other[k] + 0.3f;  // agent 1 sees something else
  for (bool close : {true, false}) {
    const std::vector<float> pos = {0.0f, 0.0f, close ? 1.0f : 3.0f, 0.0f};
    const auto a = f.run(obs, pos, ids, /*hard=*/false).first;
    const auto b = f.run(other, pos, ids, /*hard=*/false).first;
    EXPECT_EQ(f.graph.edges(), close ? 2 : 0);
    const double change = (a.row(0) - b.row(0)).cwiseAbs().maxCoeff();
    if (close)
      EXPECT_GT(change, 1e-9);
    else
      EXPECT_EQ(change, 0.0);
    EXPECT_GT((a.row(1) - b.row(1)).cwiseAbs().maxCoeff(), 1e-9);  // its own input changed
  }
}

TEST(GacrlPolicy, AnAgentHearsOnlyNeighboursWithinTheRadius) {
  expect_hears_only_neighbours(Aggregate::kMean);
}
TEST(GacrlPolicy, WithAttentionAnAgentHearsOnlyNeighboursWithinTheRadius) {
  expect_hears_only_neighbours(Aggregate::kAttention);
}

// Gradients of every parameter through the soft Gumbel path and the encoder, against central
// differences (the message noise is fixed by its key and row ids).
int checked_soft_path_gradients(Aggregate aggregate) {
  const int N = 3;
  Fixture f(N, aggregate);
  const auto obs = values(static_cast<size_t>(N) * f.layout.obs_width, 4, 1.0);
  const std::vector<float> pos = {0.0f, 0.0f, 0.7f, 0.2f, 0.1f, 0.9f};
  const std::vector<uint64_t> ids = {5, 6, 7};
  const int M = f.layout.entities();
  f.graph.build(pos.data(), 1, N, 1.5f);
  nn::Mat<double> ent(N * M, f.layout.channels());
  build_entities(obs.data(), N, f.layout, ent.data());
  entity_rows(N, M, f.seg);
  nn::Mat<double> w(N, 5), wm(N, 3);
  for (int k = 0; k < w.size(); ++k) w.data()[k] = 0.2 * k - 1.0;
  for (int k = 0; k < wm.size(); ++k) wm.data()[k] = 1.0 - 0.3 * k;
  nn::Tape<double> tape;
  auto loss = [&](bool backward) {
    tape.reset();
    const auto out = f.policy.forward(tape, tape.input(ent), f.seg, f.graph, 0.8, false,
                                      rng::StreamKey::make(3, 4, 5, 6), ids);
    const nn::Var l = tape.add(tape.sum(tape.mul(out.logits, tape.input(w))),
                               tape.sum(tape.mul(out.messages, tape.input(wm))));
    if (backward) tape.backward(l);
    return tape.scalar(l);
  };
  return test::expect_param_gradients_match(f.store, loss, 3, {"decoder", "logvar"});
}

TEST(GacrlPolicy, SoftPathGradientsMatchFiniteDifferences) {
  EXPECT_GT(checked_soft_path_gradients(Aggregate::kMean), 60);
}
// The attention's query and key projections included (more parameters checked than with mean).
TEST(GacrlPolicy, WithAttentionSoftPathGradientsMatchFiniteDifferences) {
  EXPECT_GT(checked_soft_path_gradients(Aggregate::kAttention),
            checked_soft_path_gradients(Aggregate::kMean));
}

// A task solvable only through a neighbour's message: agent 1 privately observes a bit (the sign
// of its velocity), agent 0 observes nothing and is rewarded (cross-entropy) for choosing action
// = the bit. Trained with messages (agents within the radius) agent 0 learns it and still reads
// it through hard one-hot messages; with the radius 0 (no edges) it stays at chance.
double message_task_accuracy(float radius, Aggregate aggregate = Aggregate::kMean) {
  const int E = 64, N = 2;
  const EntityLayout layout = spread_layout(N);
  const int M = layout.entities(), w = layout.obs_width;
  PolicyConfig c = small(aggregate);
  c.rounds = 1;
  nn::ParamStore<float> store;
  Policy<float> policy(store, "pi", c, rng::StreamKey::make(7, 7, 0, 0));
  nn::AdamConfig ac;
  ac.lr = 0.01;
  nn::Adam<float> adam(store, ac);
  std::vector<float> obs(static_cast<size_t>(E) * N * w), pos(static_cast<size_t>(E) * N * 2);
  for (int e = 0; e < E; ++e) pos[static_cast<size_t>(e) * 4 + 2] = 0.5f;  // agent 1 at (0.5, 0)
  std::vector<float> ent(static_cast<size_t>(E) * N * M * layout.channels());
  std::vector<int32_t> seg, labels(E), agent0(E);
  std::vector<uint64_t> ids(static_cast<size_t>(E) * N);
  entity_rows(E * N, M, seg);
  for (int e = 0; e < E; ++e) agent0[static_cast<size_t>(e)] = e * N;
  RadiusGraph graph;
  graph.build(pos.data(), E, N, radius);
  nn::Tape<float> tape;
  auto batch = [&](uint64_t b) {
    const auto key = rng::StreamKey::make(11, 12, b, 0);
    std::fill(obs.begin(), obs.end(), 0.0f);
    for (int e = 0; e < E; ++e) {
      const int bit = key.uniform(static_cast<uint64_t>(e), 0, 0) < 0.5 ? 1 : 0;
      labels[static_cast<size_t>(e)] = bit;
      obs[(static_cast<size_t>(e) * N + 1) * w] = bit ? 1.0f : -1.0f;
    }
    for (size_t r = 0; r < ids.size(); ++r) ids[r] = b * ids.size() + r;
    build_entities(obs.data(), E * N, layout, ent.data());
  };
  auto logits_of_agent0 = [&](uint64_t b, bool hard) {
    tape.reset();
    const auto f = policy.forward(tape, tape.view(ent.data(), E * N * M, layout.channels()), seg,
                                  graph, 1.0f, hard, rng::StreamKey::make(13, 14, b, 0), ids);
    return tape.gather_rows(f.logits, agent0);
  };
  for (uint64_t step = 0; step < 300; ++step) {
    batch(step);
    tape.backward(tape.cross_entropy(logits_of_agent0(step, false), labels));
    adam.step();
  }
  int right = 0, total = 0;
  for (uint64_t b = 1000; b < 1010; ++b) {
    batch(b);
    const auto logits = tape.value(logits_of_agent0(b, true));
    for (int e = 0; e < E; ++e, ++total) {
      int best = 0;
      logits.row(e).maxCoeff(&best);
      right += best == labels[static_cast<size_t>(e)];
    }
  }
  return static_cast<double>(right) / total;
}

TEST(GacrlPolicy, MessagesCarryWhatOnlyANeighbourSees) {
  const double with_messages = message_task_accuracy(1.5f);
  const double without = message_task_accuracy(0.0f);
  std::printf("message task: agent 0's accuracy %.3f with messages, %.3f without\n", with_messages,
              without);
  EXPECT_GT(with_messages, 0.95);
  EXPECT_LT(without, 0.65);  // chance is 0.5 (640 episodes: 3 sigma = 0.06)
  EXPECT_GT(without, 0.35);
  const double attention = message_task_accuracy(1.5f, Aggregate::kAttention);
  std::printf("message task with attention: %.3f\n", attention);
  EXPECT_GT(attention, 0.95);
}

}  // namespace
}  // namespace mf::gacrl
