#include "operators/gacrl/entity_encoder.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "tests/operators/nn/param_gradcheck.h"
namespace mf::gacrl {
namespace {

// simple_spread's observation for N agents and N landmarks: velocity, position, N landmark
// offsets, N - 1 other agents' offsets, then N - 1 communication slots (left out).
EntityLayout spread_layout(int N) {
  EntityLayout l;
  l.obs_width = 4 + 2 * N + 2 * (N - 1) + 2 * (N - 1);
  l.types = 4;
  l.segments = {{0, 1, 0}, {2, 1, 1}, {4, N, 2}, {4 + 2 * N, N - 1, 3}};
  return l;
}

std::vector<float> observations(int rows, int width, uint64_t seed) {
  std::vector<float> o(static_cast<size_t>(rows) * width);
  const auto key = rng::StreamKey::make(seed, 7, 0, 0);
  for (size_t i = 0; i < o.size(); ++i) o[i] = static_cast<float>(2.0 * key.uniform(i, 0, 0) - 1.0);
  return o;
}

struct Encoder {
  // pool_heads: attention-pooling heads beside the mean (0: the mean alone).
  explicit Encoder(int pool_heads = 0)
      : enc(store, "enc", config(pool_heads), rng::StreamKey::make(3, 4, 0, 0)) {}
  static EncoderConfig config(int pool_heads) {
    EncoderConfig c;
    c.hidden = 8;
    c.latent = 4;
    c.decoder_hidden = 6;
    c.pool_heads = pool_heads;
    return c;
  }
  nn::ParamStore<double> store;
  EntityEncoder<double> enc;
};

// mu of `rows` observations laid out as `layout`.
nn::Mat<double> encode(const Encoder& e, const std::vector<float>& obs, int rows,
                       const EntityLayout& layout) {
  const int M = layout.entities();
  nn::Mat<double> ent(rows * M, layout.channels());
  build_entities(obs.data(), rows, layout, ent.data());
  std::vector<int32_t> seg;
  entity_rows(rows, M, seg);
  nn::Tape<double> tape;
  const auto out = e.enc.encode(tape, tape.input(ent), seg, rows);
  return tape.value(out.mu);
}

TEST(EntityEncoder, LayoutTagsEachEntityWithItsType) {
  const EntityLayout l = spread_layout(3);
  EXPECT_EQ(l.check(), "");
  EXPECT_EQ(l.entities(), 2 + 3 + 2);
  const auto obs = observations(1, l.obs_width, 1);
  std::vector<float> ent(static_cast<size_t>(l.entities()) * l.channels());
  build_entities(obs.data(), 1, l, ent.data());
  // The third entity is the first landmark: obs[4], obs[5], type 2.
  EXPECT_EQ(ent[2 * 6 + 0], obs[4]);
  EXPECT_EQ(ent[2 * 6 + 1], obs[5]);
  EXPECT_EQ(ent[2 * 6 + 2 + 2], 1.0f);
  EXPECT_EQ(ent[2 * 6 + 2 + 0], 0.0f);
  EntityLayout bad = l;
  bad.segments.push_back({l.obs_width - 1, 1, 0});
  EXPECT_NE(bad.check().find("does not fit"), std::string::npos);
}

// A local view keeps a segment's `nearest` entities (the smallest offset norms, ties to the
// lower index) in segment order; nearest >= count reads all of them, as 0 does.
TEST(EntityEncoder, ALocalViewKeepsTheNearestEntitiesInSegmentOrder) {
  EntityLayout l = spread_layout(6);
  l.segments[2].nearest = 3;  // landmarks
  EXPECT_EQ(l.check(), "");
  EXPECT_EQ(l.entities(), 2 + 3 + 5);
  std::vector<float> obs(static_cast<size_t>(l.obs_width), 0.0f);
  // Landmark offsets with norms 5, 1, 4, 2, 2, 3: the nearest three are 1, 3 and 4 (3 and 4
  // tie with 2, which is not needed), read in that order.
  const float lm[6][2] = {{3, 4}, {1, 0}, {0, -4}, {0, 2}, {-2, 0}, {0, 3}};
  for (int k = 0; k < 6; ++k) {
    obs[4 + 2 * k] = lm[k][0];
    obs[4 + 2 * k + 1] = lm[k][1];
  }
  const int C = l.channels();
  std::vector<float> ent(static_cast<size_t>(l.entities()) * C);
  build_entities(obs.data(), 1, l, ent.data());
  const int kept[3] = {1, 3, 4};
  for (int j = 0; j < 3; ++j) {
    SCOPED_TRACE("kept landmark " + std::to_string(j));
    EXPECT_EQ(ent[(2 + j) * C + 0], lm[kept[j]][0]);
    EXPECT_EQ(ent[(2 + j) * C + 1], lm[kept[j]][1]);
    EXPECT_EQ(ent[(2 + j) * C + 2 + 2], 1.0f);
  }
  EXPECT_EQ(ent[5 * C + 2 + 3], 1.0f);  // then the other agents, all five
  // A tie at the cut goes to the lower index: with norms 1, 2, 2 and nearest 2, landmark 3 (not
  // 4) is kept.
  l.segments[2].nearest = 2;
  build_entities(obs.data(), 1, l, ent.data());
  EXPECT_EQ(ent[3 * C + 1], lm[3][1]);
  // nearest >= count is the whole segment, byte for byte.
  EntityLayout all = spread_layout(6), wide = all;
  wide.segments[2].nearest = 6;
  wide.segments[3].nearest = 99;
  EXPECT_EQ(wide.entities(), all.entities());
  const auto many = observations(3, all.obs_width, 9);
  std::vector<float> a(static_cast<size_t>(3) * all.entities() * C), b(a.size());
  build_entities(many.data(), 3, all, a.data());
  build_entities(many.data(), 3, wide, b.data());
  EXPECT_EQ(a, b);
  // A NaN offset is the farthest, so exactly `nearest` entities are still written.
  l.segments[2].nearest = 3;
  obs[4 + 2 * 3] = std::nanf("");
  std::vector<float> exact(static_cast<size_t>(l.entities()) * C);
  build_entities(obs.data(), 1, l, exact.data());
  EXPECT_EQ(exact[2 * C + 1], lm[1][1]);
  EXPECT_EQ(exact[3 * C + 0], lm[4][0]);  // landmark 3 left out, then 4 and 5 (norm 3)
  EXPECT_EQ(exact[4 * C + 1], lm[5][1]);
  EntityLayout bad = all;
  bad.segments[2].nearest = -1;
  EXPECT_NE(bad.check().find("nearest -1"), std::string::npos);
}

// With a local view of 3 landmarks and 2 agents, an agent of a team of 6 whose nearest
// entities are those of a team of 3 gets exactly the latent of that team of 3: what it was
// trained on is what it sees. Without the view the far entities change the latent.
TEST(EntityEncoder, ALocalViewEncodesALargerTeamAsTheSmallerOne) {
  for (int heads : {0, 2}) {
    SCOPED_TRACE("pool_heads " + std::to_string(heads));
    Encoder e(heads);
    const EntityLayout small = spread_layout(3);
    EntityLayout large = spread_layout(6);
    const int rows = 4;
    const auto obs3 = observations(rows, small.obs_width, 11);  // offsets within [-1, 1]
    std::vector<float> obs6(static_cast<size_t>(rows) * large.obs_width);
    for (int r = 0; r < rows; ++r) {
      const float* s = obs3.data() + static_cast<size_t>(r) * small.obs_width;
      float* o = obs6.data() + static_cast<size_t>(r) * large.obs_width;
      for (int k = 0; k < 4; ++k) o[k] = s[k];  // velocity, position
      for (int k = 0; k < 12; ++k)              // 6 landmarks: the 3 near ones at slots 0, 2, 4
        o[4 + k] = (k / 2) % 2 == 0 ? s[4 + (k / 4) * 2 + k % 2] : 5.0f + static_cast<float>(k);
      for (int k = 0; k < 10; ++k)  // 5 other agents: the 2 near ones at slots 1, 3
        o[16 + k] = (k / 2 == 1 || k / 2 == 3) ? s[10 + (k / 4) * 2 + k % 2] : -6.0f - k;
    }
    const auto mu3 = encode(e, obs3, rows, small);
    EXPECT_FALSE(encode(e, obs6, rows, large).isApprox(mu3));
    large.segments[2].nearest = 3;
    large.segments[3].nearest = 2;
    const auto mu6 = encode(e, obs6, rows, large);
    ASSERT_EQ(mu6.size(), mu3.size());
    for (int k = 0; k < mu3.size(); ++k) EXPECT_EQ(mu6.data()[k], mu3.data()[k]);
  }
}

// The same weights encode teams of 3 and 6 agents; the latent width does not change.
void expect_order_invariant(int heads);
void expect_gradients_match(int heads, int min_checked);

TEST(EntityEncoder, TheSameWeightsEncodeAnyTeamSize) {
  for (int heads : {0, 2}) {
    Encoder e(heads);
    for (int N : {3, 6, 12}) {
      const EntityLayout l = spread_layout(N);
      const auto mu = encode(e, observations(5, l.obs_width, 2), 5, l);
      EXPECT_EQ(mu.rows(), 5);
      EXPECT_EQ(mu.cols(), 4);
      EXPECT_TRUE(mu.allFinite());
    }
  }
}

// The tape-free mu (acting) is encode()'s mu bit for bit, in float and in double, with or
// without the VAE head (which only adds parameters mu does not read).
template <class T>
void expect_infer_mu_matches_encode(bool vae) {
  EncoderConfig c = Encoder::config(0);
  c.vae = vae;
  nn::ParamStore<T> store;
  const EntityEncoder<T> enc(store, "enc", c, rng::StreamKey::make(3, 4, 0, 0));
  const EntityLayout l = spread_layout(3);
  const int rows = 37, M = l.entities();
  const auto obs = observations(rows, l.obs_width, 5);
  std::vector<T> ent(static_cast<size_t>(rows) * M * l.channels());
  build_entities(obs.data(), rows, l, ent.data());
  std::vector<int32_t> seg;
  entity_rows(rows, M, seg);
  nn::Tape<T> tape;
  const auto out = enc.encode(tape, tape.view(ent.data(), rows * M, l.channels()), seg, rows);
  EXPECT_EQ(out.logvar.valid(), vae);
  const auto taped = tape.value(out.mu);
  nn::Workspace<T> ws;
  std::vector<T> mu(static_cast<size_t>(rows) * c.latent);
  enc.infer_mu(ent.data(), rows, M, ws, 0, mu.data());
  for (int r = 0; r < rows; ++r)
    for (int j = 0; j < c.latent; ++j)
      ASSERT_EQ(mu[static_cast<size_t>(r) * c.latent + j], taped(r, j)) << r << ", " << j;
}

TEST(EntityEncoder, InferMuIsEncodesMuBitForBit) {
  for (bool vae : {true, false}) {
    SCOPED_TRACE(vae ? "with the VAE head" : "without the VAE head");
    expect_infer_mu_matches_encode<float>(vae);
    expect_infer_mu_matches_encode<double>(vae);
  }
  // Without the VAE head the encoder has fewer parameters: no log sigma^2 head, no decoder.
  EncoderConfig c = Encoder::config(0);
  nn::ParamCount<double> with, without;
  EntityEncoder<double>::count(with, c);
  c.vae = false;
  EntityEncoder<double>::count(without, c);
  EXPECT_LT(without.scalars(), with.scalars());
}

// Entities of one type form a set: reordering the landmarks leaves the latent unchanged.
TEST(EntityEncoder, IsInvariantToTheOrderOfEntitiesOfAType) {
  for (int heads : {0, 2}) {
    SCOPED_TRACE("pool_heads " + std::to_string(heads));
    expect_order_invariant(heads);
  }
}

void expect_order_invariant(int heads) {
  Encoder e(heads);
  const EntityLayout l = spread_layout(3);
  auto obs = observations(4, l.obs_width, 3);
  const auto mu = encode(e, obs, 4, l);
  for (int r = 0; r < 4; ++r) {  // landmarks 0 and 2 swap places
    float* o = obs.data() + static_cast<size_t>(r) * l.obs_width;
    std::swap(o[4], o[8]);
    std::swap(o[5], o[9]);
  }
  const auto swapped = encode(e, obs, 4, l);
  for (int k = 0; k < mu.size(); ++k) EXPECT_NEAR(swapped.data()[k], mu.data()[k], 1e-12);
  obs[4] += 0.5f;  // but a changed landmark changes it
  EXPECT_FALSE(encode(e, obs, 4, l).isApprox(mu));
}

// Analytic gradients of the encoder and decoder parameters against central differences, with
// the mean alone and with two attention heads beside it (their score layers included).
TEST(EntityEncoder, GradientsMatchFiniteDifferences) {
  expect_gradients_match(0, 40);
  expect_gradients_match(2, 40);
}

void expect_gradients_match(int heads, int min_checked) {
  SCOPED_TRACE("pool_heads " + std::to_string(heads));
  Encoder e(heads);
  const EntityLayout l = spread_layout(3);
  const int rows = 3, M = l.entities();
  const auto obs = observations(rows, l.obs_width, 4);
  nn::Mat<double> ent(rows * M, l.channels());
  build_entities(obs.data(), rows, l, ent.data());
  std::vector<int32_t> seg;
  entity_rows(rows, M, seg);
  nn::Mat<double> w(rows, 4);
  for (int k = 0; k < w.size(); ++k) w.data()[k] = 0.3 * k - 1.0;
  const auto key = rng::StreamKey::make(5, 6, 7, 8);
  nn::Tape<double> tape;
  auto loss = [&](bool backward) {
    tape.reset();
    const nn::Var x = tape.input(ent);
    const auto out = e.enc.encode(tape, x, seg, rows);
    const nn::Var l1 = tape.sum(tape.mul(out.mu, tape.input(w)));
    const nn::Var l2 = tape.sum(tape.mul(out.logvar, tape.input(w)));
    const nn::Var total = tape.add(tape.add(l1, l2), e.enc.vae_loss(tape, out, x, seg, 0.5, key));
    if (backward) tape.backward(total);
    return tape.scalar(total);
  };
  EXPECT_GT(test::expect_param_gradients_match(e.store, loss, 5), min_checked);
}

}  // namespace
}  // namespace mf::gacrl
