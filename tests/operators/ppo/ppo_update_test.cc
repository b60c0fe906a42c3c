// Tests of the PPO update pieces: clipped surrogate, value clipping, the direction of one update,
// state save/load, and input building.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "operators/ppo/actor.h"
#include "operators/ppo/critic.h"
#include "operators/ppo/inputs.h"
#include "tests/operators/ppo/ppo_test_inputs.h"

namespace mf::ppo {
namespace {

using test::make_inputs;

TaskShape small_shape() {
  return test::shape3();
}

double grad_sq_norm(const nn::ParamStore<float>& s) {
  double g = 0.0;
  for (size_t i = 0; i < s.size(); ++i) g += static_cast<double>(s.grads()[i]) * s.grads()[i];
  return g;
}

// Log-probs of the actions under the current actor (forward only).
std::vector<float> log_probs_of(const PpoActor& actor, const std::vector<float>& in, int rows,
                                const std::vector<int32_t>& actions) {
  nn::Workspace<float> ws;
  auto logits = actor.logits_rows(0, rows, in.data(), ws);
  std::vector<float> lp(static_cast<size_t>(rows));
  for (int r = 0; r < rows; ++r) {
    float mx = logits(r, 0);
    for (int a = 1; a < logits.cols(); ++a) mx = std::max(mx, logits(r, a));
    double z = 0.0;
    for (int a = 0; a < logits.cols(); ++a) z += std::exp(static_cast<double>(logits(r, a) - mx));
    lp[static_cast<size_t>(r)] = static_cast<float>(logits(r, actions[r]) - mx - std::log(z));
  }
  return lp;
}

TEST(PpoActor, SurrogateGradientIsZeroOutsideTheClipRange) {
  PpoConfig c;
  c.entropy_coef = 0.0;  // only the surrogate contributes
  TaskShape s = small_shape();
  PpoActor actor(c, s, 7);
  const int rows = 32;
  auto in = make_inputs(rows, actor.input_dim(), 1);
  std::vector<int32_t> act(rows);
  for (int r = 0; r < rows; ++r) act[r] = r % 5;
  auto lp = log_probs_of(actor, in, rows, act);
  std::vector<float> adv(rows, 1.0f), old(rows);
  // Positive advantages with ratio = e^0.5 > 1.2: the clipped term is the minimum, gradient 0.
  for (int r = 0; r < rows; ++r) old[r] = lp[r] - 0.5f;
  actor.compute_gradients(in.data(), rows, act.data(), old.data(), adv.data());
  EXPECT_EQ(grad_sq_norm(actor.params()), 0.0);
  // Negative advantages with ratio = e^-0.5 < 0.8: clipped again.
  for (int r = 0; r < rows; ++r) {
    old[r] = lp[r] + 0.5f;
    adv[r] = -1.0f;
  }
  actor.compute_gradients(in.data(), rows, act.data(), old.data(), adv.data());
  EXPECT_EQ(grad_sq_norm(actor.params()), 0.0);
  // Inside the range (ratio = 1) the gradient is not zero.
  actor.compute_gradients(in.data(), rows, act.data(), lp.data(), adv.data());
  EXPECT_GT(grad_sq_norm(actor.params()), 0.0);
  // Positive advantage but ratio below the range (e^-0.5): min picks the unclipped term, which
  // still has a gradient (PPO only stops pushing further in the advantaged direction).
  for (int r = 0; r < rows; ++r) {
    old[r] = lp[r] + 0.5f;
    adv[r] = 1.0f;
  }
  actor.compute_gradients(in.data(), rows, act.data(), old.data(), adv.data());
  EXPECT_GT(grad_sq_norm(actor.params()), 0.0);
}

TEST(PpoActor, OneUpdateRaisesLogProbOfAdvantagedActions) {
  PpoConfig c;
  TaskShape s = small_shape();
  PpoActor actor(c, s, 3);
  const int rows = 256;
  auto in = make_inputs(rows, actor.input_dim(), 2);
  std::vector<int32_t> act(rows);
  std::vector<float> adv(rows);
  for (int r = 0; r < rows; ++r) {
    act[r] = (r * 7) % 5;
    adv[r] = (r % 2 == 0) ? 1.0f : -1.0f;
  }
  auto before = log_probs_of(actor, in, rows, act);
  actor.compute_gradients(in.data(), rows, act.data(), before.data(), adv.data());
  actor.apply_gradients();
  auto after = log_probs_of(actor, in, rows, act);
  double up = 0.0, down = 0.0;
  for (int r = 0; r < rows; ++r) (r % 2 == 0 ? up : down) += after[r] - before[r];
  EXPECT_GT(up / (rows / 2), 0.0);
  EXPECT_LT(down / (rows / 2), 0.0);
}

TEST(PpoActor, GreedyActsArgmaxAndSamplingFollowsTheStream) {
  PpoConfig c;
  c.policy_out_gain = 3.0;  // peaked logits
  TaskShape s = small_shape();
  PpoActor actor(c, s, 5);
  const int rows = 300;
  auto in = make_inputs(rows, actor.input_dim(), 3);
  nn::Workspace<float> ws;
  std::vector<int32_t> a(rows), b(rows), g(rows);
  std::vector<float> lp(rows);
  auto key = rng::StreamKey::make(1, rng::stream_id("ppo.act"), 0, 0);
  actor.act_rows(0, rows, in.data(), key, false, a.data(), lp.data(), ws);
  // The same rows acted in two blocks give the same actions (keyed by env, agent).
  actor.act_rows(0, 150, in.data(), key, false, b.data(), nullptr, ws);
  actor.act_rows(150, rows, in.data(), key, false, b.data(), nullptr, ws);
  EXPECT_EQ(a, b);
  auto lp_check = log_probs_of(actor, in, rows, a);
  for (int r = 0; r < rows; ++r) EXPECT_NEAR(lp[r], lp_check[r], 1e-5);
  actor.act_rows(0, rows, in.data(), key, true, g.data(), nullptr, ws);
  auto logits = actor.logits_rows(0, rows, in.data(), ws);
  int agree = 0;
  for (int r = 0; r < rows; ++r) {
    int best = 0;
    for (int k = 1; k < 5; ++k)
      if (logits(r, k) > logits(r, best)) best = k;
    EXPECT_EQ(g[r], best);
    agree += a[r] == g[r];
  }
  // Sampling is not greedy, but with peaked logits it mostly agrees.
  EXPECT_LT(agree, rows);
  EXPECT_GT(agree, rows / 3);
}

TEST(PpoActor, FeatureNormMakesTheLogitsInvariantToEachRowsScaleAndShift) {
  PpoConfig c;
  c.policy_out_gain = 1.0;
  TaskShape s = small_shape();
  const int rows = 16;
  for (bool ln : {true, false}) {
    c.feature_norm = ln;
    PpoActor actor(c, s, 21);
    auto in = make_inputs(rows, actor.input_dim(), 6);
    std::vector<float> moved(in.size());
    for (size_t k = 0; k < in.size(); ++k) moved[k] = 3.0f * in[k] + 0.5f;
    nn::Workspace<float> w1, w2;
    auto a = actor.logits_rows(0, rows, in.data(), w1);
    auto b = actor.logits_rows(0, rows, moved.data(), w2);
    double diff = 0.0;
    for (int r = 0; r < rows; ++r)
      for (int j = 0; j < 5; ++j) diff = std::max(diff, std::abs(double(a(r, j)) - b(r, j)));
    if (ln)
      EXPECT_LT(diff, 1e-4);  // LayerNorm removes the per-row affine change
    else
      EXPECT_GT(diff, 1e-2);  // without it the logits see the change
  }
}

TEST(PpoCritic, ValueClippingStopsGradientBeyondTheClipRange) {
  PpoConfig c;
  c.use_value_norm = false;
  c.use_value_clip = true;  // off by default
  TaskShape s = small_shape();
  PpoCritic critic(c, s, 11);
  const int rows = 64;
  auto in = make_inputs(rows, critic.input_dim(), 4);
  std::vector<float> v(rows);
  nn::Workspace<float> ws;
  critic.values_rows(0, rows, in.data(), v.data(), ws);
  // old = v - 0.5 (v already moved beyond the clip 0.2 above old) and target far above: the
  // clipped loss is larger, its value is pinned at old + 0.2, so no gradient reaches the net.
  std::vector<float> old(rows), ret(rows);
  for (int r = 0; r < rows; ++r) {
    old[r] = v[r] - 0.5f;
    ret[r] = v[r] + 5.0f;
  }
  CriticStats st = critic.compute_gradients(in.data(), rows, ret.data(), old.data());
  EXPECT_EQ(grad_sq_norm(critic.params()), 0.0);
  EXPECT_DOUBLE_EQ(st.clip_fraction, 1.0);
  // Loss = Huber(5.3) since the clipped prediction is old + 0.2 = v - 0.3.
  EXPECT_NEAR(st.value_loss, 0.5 * 5.3 * 5.3, 1e-3);
  // Target below: now the unclipped loss is the larger one and the gradient flows.
  for (int r = 0; r < rows; ++r) ret[r] = v[r] - 5.0f;
  st = critic.compute_gradients(in.data(), rows, ret.data(), old.data());
  EXPECT_GT(grad_sq_norm(critic.params()), 0.0);
  EXPECT_NEAR(st.value_loss, 0.5 * 5.0 * 5.0, 1e-3);
  EXPECT_DOUBLE_EQ(st.clip_fraction, 0.0);  // the unclipped loss won on every row
  // Inside the clip range both losses are equal: nothing counts as clipped.
  for (int r = 0; r < rows; ++r) old[r] = v[r] - 0.1f;
  st = critic.compute_gradients(in.data(), rows, ret.data(), old.data());
  EXPECT_DOUBLE_EQ(st.clip_fraction, 0.0);
}

TEST(PpoCritic, HuberLossIsLinearBeyondDelta) {
  PpoConfig c;
  c.use_value_norm = false;
  c.use_value_clip = false;
  c.huber_delta = 1.0;
  TaskShape s = small_shape();
  PpoCritic critic(c, s, 12);
  const int rows = 16;
  auto in = make_inputs(rows, critic.input_dim(), 5);
  std::vector<float> v(rows), ret(rows);
  nn::Workspace<float> ws;
  critic.values_rows(0, rows, in.data(), v.data(), ws);
  for (int r = 0; r < rows; ++r) ret[r] = v[r] + 4.0f;
  CriticStats st = critic.compute_gradients(in.data(), rows, ret.data(), v.data());
  EXPECT_NEAR(st.value_loss, 4.0 - 0.5, 1e-4);
}

TEST(PpoCritic, UpdatesMoveValuesTowardReturns) {
  PpoConfig c;
  c.use_value_clip = false;
  c.use_value_norm = false;
  TaskShape s = small_shape();
  PpoCritic critic(c, s, 13);
  const int rows = 128;
  auto in = make_inputs(rows, critic.input_dim(), 6);
  std::vector<float> v(rows), ret(rows, 3.0f);
  nn::Workspace<float> ws;
  critic.values_rows(0, rows, in.data(), v.data(), ws);
  double first = critic.compute_gradients(in.data(), rows, ret.data(), v.data()).value_loss;
  critic.apply_gradients();
  for (int k = 0; k < 200; ++k) {
    critic.compute_gradients(in.data(), rows, ret.data(), v.data());
    critic.apply_gradients();
  }
  double last = critic.compute_gradients(in.data(), rows, ret.data(), v.data()).value_loss;
  EXPECT_LT(last, 0.05 * first);
}

TEST(PpoState, SaveLoadRoundTripsActorCriticOptimisersAndValueNorm) {
  PpoConfig c;
  c.use_value_norm = true;  // off by default; its state must round-trip
  TaskShape s = small_shape();
  PpoActor a1(c, s, 1), a2(c, s, 2);
  PpoCritic c1(c, s, 1), c2(c, s, 2);
  const int rows = 32;
  auto ain = make_inputs(rows, a1.input_dim(), 7);
  auto cin = make_inputs(rows, c1.input_dim(), 8);
  std::vector<int32_t> act(rows, 2);
  std::vector<float> adv(rows, 1.0f), ret(rows, 2.0f), v(rows, 0.0f);
  auto lp = log_probs_of(a1, ain, rows, act);
  a1.compute_gradients(ain.data(), rows, act.data(), lp.data(), adv.data());
  a1.apply_gradients();
  c1.value_norm_mut().update(ret.data(), rows);
  c1.compute_gradients(cin.data(), rows, ret.data(), v.data());
  c1.apply_gradients();

  StateDict d;
  a1.save_state(d, "actor/");
  c1.save_state(d, "critic/");
  ASSERT_TRUE(a2.load_state(d, "actor/").ok());
  ASSERT_TRUE(c2.load_state(d, "critic/").ok());
  EXPECT_EQ(a2.optimizer().steps(), 1);
  EXPECT_DOUBLE_EQ(c2.value_norm()->mean(0), c1.value_norm()->mean(0));
  // Identical next steps from identical state.
  for (auto* a : {&a1, &a2}) {
    a->compute_gradients(ain.data(), rows, act.data(), lp.data(), adv.data());
    a->apply_gradients();
  }
  for (size_t i = 0; i < a1.params().size(); ++i)
    ASSERT_EQ(a1.params().values()[i], a2.params().values()[i]);
  for (auto* cr : {&c1, &c2}) {
    cr->compute_gradients(cin.data(), rows, ret.data(), v.data());
    cr->apply_gradients();
  }
  for (size_t i = 0; i < c1.params().size(); ++i)
    ASSERT_EQ(c1.params().values()[i], c2.params().values()[i]);
}

TEST(PpoState, IppoActorLoadsIntoMappoWhileTheCriticIsRebuilt) {
  PpoConfig ippo;
  ippo.critic = CriticKind::kIndependent;
  PpoConfig mappo;
  TaskShape s = small_shape();
  PpoActor a_ippo(ippo, s, 1), a_mappo(mappo, s, 2);
  PpoCritic c_ippo(ippo, s, 1), c_mappo(mappo, s, 2);
  StateDict d;
  a_ippo.save_state(d, "actor/");
  c_ippo.save_state(d, "critic/");
  EXPECT_TRUE(a_mappo.load_state(d, "actor/").ok());
  Status st = c_mappo.load_state(d, "critic/");
  EXPECT_FALSE(st.ok());  // input widths differ: 18 vs 57
  EXPECT_NE(st.message().find("critic"), std::string::npos);
}

TEST(PpoInputs, CentralisedCriticSeesAllObservationsPlusAgentId) {
  PpoConfig c;
  TaskShape s = small_shape();
  const int E = 2, N = 3;
  std::vector<float> obs(static_cast<size_t>(E) * N * s.obs_dim);
  for (size_t k = 0; k < obs.size(); ++k) obs[k] = static_cast<float>(k);
  const int w = critic_input_dim(c, s);
  ASSERT_EQ(w, 54 + 3);
  std::vector<float> out(static_cast<size_t>(E) * N * w, -1.0f);
  build_critic_input_rows(c, s, 1, 2, obs.data(), out.data());  // only env 1
  for (int i = 0; i < N; ++i) {
    const float* row = out.data() + static_cast<size_t>(1 * N + i) * w;
    for (int d = 0; d < 54; ++d) EXPECT_EQ(row[d], static_cast<float>(54 + d));
    for (int j = 0; j < N; ++j) EXPECT_EQ(row[54 + j], i == j ? 1.0f : 0.0f);
  }
  EXPECT_EQ(out[0], -1.0f);  // env 0 untouched
  PpoConfig ip;
  ip.critic = CriticKind::kIndependent;
  ASSERT_EQ(critic_input_dim(ip, s), 18);
  std::vector<float> out2(static_cast<size_t>(E) * N * 18);
  build_critic_input_rows(ip, s, 0, 2, obs.data(), out2.data());
  EXPECT_EQ(out2, obs);
  PpoConfig ida;
  ida.actor_agent_id = true;
  ASSERT_EQ(actor_input_dim(ida, s), 21);
}

TEST(PpoConfig, CheckNamesTheBadField) {
  PpoConfig c;
  EXPECT_EQ(c.check(), "");
  c.epochs = 0;
  EXPECT_NE(c.check().find("epochs"), std::string::npos);
}

// Validation's memory estimate: what bytes_for predicts from the config is what a built network
// holds (parameters, gradients, Adam moments) and what its save_state copies, for each input
// variant.
TEST(PpoMemory, BytesForIsWhatTheActorAndTheCriticHold) {
  for (int variant = 0; variant < 3; ++variant) {
    PpoConfig c;
    c.actor_net = {variant == 2 ? 37 : 64, variant == 2 ? 3 : 2};
    c.critic_net = {variant == 2 ? 5 : 64, variant == 2 ? 4 : 2};
    c.feature_norm = variant == 1;
    c.actor_agent_id = variant == 1;
    c.critic = variant == 2 ? CriticKind::kIndependent : CriticKind::kCentralised;
    c.critic_agent_id = variant == 2;
    const TaskShape s = small_shape();
    PpoActor actor(c, s, 1);
    PpoCritic critic(c, s, 1);
    EXPECT_EQ(PpoActor::bytes_for(c, s).held, actor.allocated_bytes()) << "variant " << variant;
    EXPECT_EQ(PpoCritic::bytes_for(c, s).held, critic.allocated_bytes()) << "variant " << variant;
    EXPECT_EQ(actor.allocated_bytes(), static_cast<int64_t>(16 * actor.params().size()));
    StateDict a, v;
    actor.save_state(a, "");
    critic.save_state(v, "");
    EXPECT_EQ(PpoActor::bytes_for(c, s).saved, a.tensor_bytes()) << "variant " << variant;
    EXPECT_EQ(PpoCritic::bytes_for(c, s).saved, v.tensor_bytes()) << "variant " << variant;
    EXPECT_EQ(a.tensor_bytes(), static_cast<int64_t>(12 * actor.params().num_scalars()));
  }
}

}  // namespace
}  // namespace mf::ppo
