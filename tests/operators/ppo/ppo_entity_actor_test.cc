// Tests of the PPO actor's entity trunk (PpoConfig::actor_entities): acting and the update read
// the same bits, the policy does not depend on the order of landmarks or of the other agents,
// it learns in the right direction, and its memory estimate and state round trip hold (its
// gradients against finite differences: ppo_gradcheck_test.cc).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "operators/ppo/actor.h"
#include "tests/operators/ppo/ppo_test_inputs.h"

namespace mf::ppo {
namespace {

using test::make_inputs;
using test::shape3;

PpoConfig entity_config(bool agent_id) {
  PpoConfig c;
  c.policy_out_gain = 1.0;  // non-trivial logits
  c.actor_agent_id = agent_id;
  c.actor_entities = test::entity_trunk3();
  return c;
}

std::vector<float> logits_of(const PpoActor& a, const std::vector<float>& in, int rows) {
  nn::Workspace<float> ws;
  auto l = a.logits_rows(0, rows, in.data(), ws);
  return std::vector<float>(l.data(), l.data() + l.size());
}

// log softmax(x)[a] over the 5 logits at x, in double.
double log_prob(const float* x, int a) {
  const double mx = *std::max_element(x, x + 5);
  double z = 0.0;
  for (int j = 0; j < 5; ++j) z += std::exp(x[j] - mx);
  return x[a] - mx - std::log(z);
}

double max_abs_diff(const std::vector<float>& a, const std::vector<float>& b) {
  double d = 0.0;
  for (size_t i = 0; i < a.size(); ++i) d = std::max(d, std::abs(double(a[i]) - b[i]));
  return d;
}

TEST(PpoEntityActor, ActingAndTheUpdateComputeTheSameLogProbabilities) {
  for (bool id : {false, true}) {
    PpoActor actor(entity_config(id), shape3(), 7);
    const int rows = 120;
    auto in = make_inputs(rows, actor.input_dim(), 1);
    if (id)  // a real one-hot id after the observation
      for (int r = 0; r < rows; ++r)
        for (int k = 0; k < 3; ++k) in[static_cast<size_t>(r) * 21 + 18 + k] = k == r % 3;
    std::vector<int32_t> act(rows);
    std::vector<float> lp(rows), adv(rows, 1.0f);
    nn::Workspace<float> ws;
    actor.act_rows(0, rows, in.data(), rng::StreamKey::make(1, 2, 0, 0), false, act.data(),
                   lp.data(), ws);
    // The taped forward of the update gives acting's log-probs: ratio 1, KL 0 up to the float
    // rounding of the two log-softmax implementations (the MLP actor's is ~1e-9 too; the
    // encoder's mu is the same bits on both paths, EntityEncoder.InferMuIsEncodesMuBitForBit).
    const ActorStats st =
        actor.compute_gradients(in.data(), rows, act.data(), lp.data(), adv.data());
    EXPECT_LT(std::abs(st.approx_kl), 1e-7) << "agent id " << id;
    EXPECT_EQ(st.clip_fraction, 0.0) << "agent id " << id;
    EXPECT_NE(st.entropy, 0.0);
  }
}

TEST(PpoEntityActor, ThePolicyDoesNotDependOnTheOrderOfLandmarksOrOtherAgents) {
  PpoConfig mlp;
  mlp.policy_out_gain = 1.0;
  for (bool entity : {true, false}) {
    PpoActor actor(entity ? entity_config(false) : mlp, shape3(), 9);
    const int rows = 32;
    const auto in = make_inputs(rows, 18, 2);
    std::vector<float> swapped = in;  // landmarks 0 <-> 2 and the two other agents swapped
    for (int r = 0; r < rows; ++r) {
      float* o = swapped.data() + static_cast<size_t>(r) * 18;
      std::swap_ranges(o + 4, o + 6, o + 8);
      std::swap_ranges(o + 10, o + 12, o + 12);
    }
    std::vector<float> moved = in;  // an entity really moved: the logits must see it
    for (int r = 0; r < rows; ++r) moved[static_cast<size_t>(r) * 18 + 4] += 0.5f;
    const auto base = logits_of(actor, in, rows);
    if (entity)
      EXPECT_LT(max_abs_diff(base, logits_of(actor, swapped, rows)), 1e-6);  // mean: rounding only
    else
      EXPECT_GT(max_abs_diff(base, logits_of(actor, swapped, rows)), 1e-3);  // the MLP sees order
    EXPECT_GT(max_abs_diff(base, logits_of(actor, moved, rows)), 1e-3) << "entity " << entity;
  }
}

TEST(PpoEntityActor, OneUpdateRaisesTheLogProbabilityOfAdvantagedActions) {
  PpoActor actor(entity_config(false), shape3(), 3);
  const int rows = 256;
  const auto in = make_inputs(rows, actor.input_dim(), 2);
  std::vector<int32_t> act(rows);
  std::vector<float> before(rows), after(rows), adv(rows);
  nn::Workspace<float> ws;
  const auto key = rng::StreamKey::make(5, 6, 0, 0);
  actor.act_rows(0, rows, in.data(), key, false, act.data(), before.data(), ws);
  for (int r = 0; r < rows; ++r) adv[r] = r % 2 == 0 ? 1.0f : -1.0f;
  actor.compute_gradients(in.data(), rows, act.data(), before.data(), adv.data());
  actor.apply_gradients();
  // Log-probs of the same actions after the step (acting again with the same key and inputs
  // would pick other actions where the policy moved; read them from the logits instead).
  const auto l = logits_of(actor, in, rows);
  double up = 0.0, down = 0.0;
  for (int r = 0; r < rows; ++r) {
    after[r] = static_cast<float>(log_prob(l.data() + static_cast<size_t>(r) * 5, act[r]));
    (r % 2 == 0 ? up : down) += after[r] - before[r];
  }
  EXPECT_GT(up, 0.0);
  EXPECT_LT(down, 0.0);
}

TEST(PpoEntityActor, MemoryEstimateAndStateRoundTrip) {
  for (bool id : {false, true}) {
    const PpoConfig c = entity_config(id);
    PpoActor actor(c, shape3(), 1);
    EXPECT_EQ(PpoActor::bytes_for(c, shape3()).held, actor.allocated_bytes());
    StateDict d;
    actor.save_state(d, "a/");
    EXPECT_EQ(PpoActor::bytes_for(c, shape3()).saved, d.tensor_bytes());
    // No VAE head: the encoder adds its per-entity layers and mu only.
    nn::ParamCount<float> n;
    gacrl::EntityInput::count(n, *c.actor_entities);
    const int64_t enc = (6 * 32 + 32) + (32 * 32 + 32) + (32 * 8 + 8);
    EXPECT_EQ(n.scalars(), enc);
    PpoActor other(c, shape3(), 2);
    ASSERT_TRUE(other.load_state(d, "a/").ok());
    const int rows = 10;
    const auto in = make_inputs(rows, actor.input_dim(), 8);
    EXPECT_EQ(logits_of(actor, in, rows), logits_of(other, in, rows));
  }
}

TEST(PpoEntityActor, ConfigRefusesAFlatInputNormaliserAndAVaeHead) {
  PpoConfig c = entity_config(false);
  EXPECT_EQ(c.check(), "");
  c.feature_norm = true;
  EXPECT_NE(c.check().find("feature_norm"), std::string::npos) << c.check();
  c = entity_config(false);
  c.actor_entities->encoder.vae = true;
  EXPECT_NE(c.check().find("no VAE head"), std::string::npos) << c.check();
  c = entity_config(false);
  c.actor_entities->encoder.types = 3;  // the layout tags 4 types
  EXPECT_NE(c.check().find("the layout's types"), std::string::npos) << c.check();
  c = entity_config(false);
  c.actor_entities->layout.segments.push_back({16, 2, 2});  // past the row
  EXPECT_NE(c.check().find("does not fit"), std::string::npos) << c.check();
}

}  // namespace
}  // namespace mf::ppo
