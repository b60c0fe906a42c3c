// Finite-difference checks of the PPO losses: the analytic gradients of the actor's clipped
// surrogate + entropy bonus and of the critic's clipped Huber value loss must match central
// differences of the same loss evaluated independently (in double, from forward-only outputs),
// with the LayerNorm input (feature_norm) on, so its forward-only and taped paths are checked too.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "operators/ppo/actor.h"
#include "operators/ppo/critic.h"
#include "tests/operators/ppo/ppo_test_inputs.h"

namespace mf::ppo {
namespace {

using test::make_inputs;
using test::shape3;

struct ActorCase {
  std::vector<float> in, old_lp, adv;
  std::vector<int32_t> act;
  int rows = 0;
};

// `rows` seeded actor inputs of `a`, the other columns sized (the tests fill them).
ActorCase sized_case(const PpoActor& a, int rows) {
  ActorCase k;
  k.rows = rows;
  k.in = make_inputs(rows, a.input_dim(), 4);
  k.act.resize(rows);
  k.adv.resize(rows);
  k.old_lp.resize(rows);
  return k;
}

// The actor's loss recomputed in double from its logits: -mean(min(rA, clip(r)A)) - c * H.
double actor_loss(const PpoActor& a, const ActorCase& k) {
  nn::Workspace<float> ws;
  auto logits = a.logits_rows(0, k.rows, k.in.data(), ws);
  const double clip = a.config().clip;
  double surr = 0.0, ent = 0.0;
  for (int r = 0; r < k.rows; ++r) {
    double mx = logits(r, 0);
    for (int j = 1; j < logits.cols(); ++j) mx = std::max(mx, static_cast<double>(logits(r, j)));
    double z = 0.0;
    for (int j = 0; j < logits.cols(); ++j) z += std::exp(logits(r, j) - mx);
    const double log_z = std::log(z) + mx;
    for (int j = 0; j < logits.cols(); ++j) {
      const double lp = logits(r, j) - log_z;
      ent -= std::exp(lp) * lp;
    }
    const double lp = logits(r, k.act[r]) - log_z;
    const double ratio = std::exp(lp - k.old_lp[r]);
    const double A = k.adv[r];
    surr += std::min(ratio * A, std::clamp(ratio, 1.0 - clip, 1.0 + clip) * A);
  }
  return -surr / k.rows - a.config().entropy_coef * ent / k.rows;
}

// Central differences on a spread of parameter indices vs the analytic gradient.
template <class Loss>
void expect_gradients_match(nn::ParamStore<float>& store, Loss loss, double h, double rel_tol) {
  std::vector<float> analytic(store.grads(), store.grads() + store.size());
  double max_abs = 0.0;
  for (float g : analytic) max_abs = std::max(max_abs, static_cast<double>(std::abs(g)));
  ASSERT_GT(max_abs, 0.0);
  double err2 = 0.0, ref2 = 0.0;
  int checked = 0, bad = 0;
  for (size_t i = 0; i < store.size(); i += 7) {
    float& p = store.values()[i];
    const float saved = p;
    p = saved + static_cast<float>(h);
    const double up = loss();
    p = saved - static_cast<float>(h);
    const double down = loss();
    p = saved;
    const double fd = (up - down) / (2.0 * h);
    err2 += (fd - analytic[i]) * (fd - analytic[i]);
    ref2 += static_cast<double>(analytic[i]) * analytic[i];
    // A central difference that straddles a ReLU kink is wrong by O(1); allow a few of those.
    if (std::abs(fd - analytic[i]) > rel_tol * max_abs) ++bad;
    ++checked;
  }
  EXPECT_GT(checked, 100);
  EXPECT_LE(bad, checked / 50) << bad << " of " << checked << " parameters disagree";
  EXPECT_LT(std::sqrt(err2 / ref2), 2.0 * rel_tol);
}

TEST(PpoGradients, ActorSurrogateAndEntropyMatchFiniteDifferences) {
  PpoConfig c;
  c.policy_out_gain = 1.0;  // non-trivial logits, so the entropy term matters
  c.entropy_coef = 0.05;
  c.feature_norm = true;  // through the optional LayerNorm input too
  PpoActor actor(c, shape3(), 11);
  ActorCase k = sized_case(actor, 96);
  nn::Workspace<float> ws;
  auto logits = actor.logits_rows(0, k.rows, k.in.data(), ws);
  // Old log-probs offset from the current ones by +-0.05 (ratio inside the clip range) or +-0.5
  // (outside), with advantages of both signs: every branch of the min/clip is exercised, and
  // no row sits near a kink.
  const float offsets[4] = {-0.5f, -0.05f, 0.05f, 0.5f};
  for (int r = 0; r < k.rows; ++r) {
    k.act[r] = (r * 3) % 5;
    double mx = logits(r, 0), z = 0.0;
    for (int j = 1; j < 5; ++j) mx = std::max(mx, static_cast<double>(logits(r, j)));
    for (int j = 0; j < 5; ++j) z += std::exp(logits(r, j) - mx);
    const double lp = logits(r, k.act[r]) - mx - std::log(z);
    k.old_lp[r] = static_cast<float>(lp) + offsets[r % 4];
    k.adv[r] = (r / 4) % 2 == 0 ? 1.0f + 0.01f * r : -0.5f - 0.01f * r;
  }
  ActorStats st =
      actor.compute_gradients(k.in.data(), k.rows, k.act.data(), k.old_lp.data(), k.adv.data());
  EXPECT_NEAR(st.policy_loss - c.entropy_coef * st.entropy, actor_loss(actor, k), 1e-5);
  expect_gradients_match(
      actor.params(), [&] { return actor_loss(actor, k); }, 1e-3, 2e-2);
}

// The same through the actor's entity encoder (with the agent id passed through beside mu): the
// gradient reaches the encoder's first layer and matches finite differences.
TEST(PpoGradients, ActorThroughTheEntityEncoderMatchesFiniteDifferences) {
  PpoConfig c;
  c.policy_out_gain = 1.0;
  c.entropy_coef = 0.05;
  c.actor_agent_id = true;
  c.actor_entities = test::entity_trunk3();
  PpoActor actor(c, shape3(), 11);
  ActorCase k = sized_case(actor, 48);
  nn::Workspace<float> ws;
  actor.act_rows(0, k.rows, k.in.data(), rng::StreamKey::make(3, 4, 0, 0), false, k.act.data(),
                 k.old_lp.data(), ws);
  for (int r = 0; r < k.rows; ++r) {
    k.old_lp[r] += r % 2 == 0 ? 0.05f : -0.05f;  // inside the clip range, away from its kinks
    k.adv[r] = r % 3 == 0 ? -1.0f : 1.0f + 0.01f * r;
  }
  actor.compute_gradients(k.in.data(), k.rows, k.act.data(), k.old_lp.data(), k.adv.data());
  const float* g = actor.params().grads();  // the encoder's first layer is the first tensor
  EXPECT_GT(std::count_if(g, g + 6 * 32, [](float v) { return v != 0.0f; }), 6 * 32 / 2);
  expect_gradients_match(
      actor.params(), [&] { return actor_loss(actor, k); }, 1e-3, 2e-2);
}

TEST(PpoGradients, CriticClippedHuberLossMatchesFiniteDifferences) {
  PpoConfig c;
  c.feature_norm = true;    // through the optional LayerNorm input too
  c.huber_delta = 1.0;      // some rows beyond delta, so both Huber branches are exercised
  c.use_value_clip = true;  // off by default; checked here
  PpoCritic critic(c, shape3(), 12);
  const int rows = 96;
  auto in = make_inputs(rows, critic.input_dim(), 5);
  std::vector<float> v(rows), old(rows), ret(rows);
  nn::Workspace<float> ws;
  critic.values_rows(0, rows, in.data(), v.data(), ws);
  // Value norm is at its initial identity, so targets = returns. Old values 0.05 or 0.5 away
  // from the current ones (inside / outside the 0.2 value clip), returns near and far.
  for (int r = 0; r < rows; ++r) {
    old[r] = v[r] + ((r % 4) < 2 ? 0.05f : 0.5f) * ((r % 2) ? 1.0f : -1.0f);
    ret[r] = v[r] + ((r / 4) % 3 == 0 ? 3.0f : 0.3f) * ((r / 2) % 2 ? 1.0f : -1.0f);
  }
  auto loss = [&] {
    std::vector<float> cur(rows);
    nn::Workspace<float> w;
    critic.values_rows(0, rows, in.data(), cur.data(), w);
    const double d = c.huber_delta, clip = c.value_clip;
    auto huber = [d](double e) {
      return std::abs(e) <= d ? 0.5 * e * e : d * (std::abs(e) - 0.5 * d);
    };
    double s = 0.0;
    for (int r = 0; r < rows; ++r) {
      const double vc = old[r] + std::clamp(cur[r] - static_cast<double>(old[r]), -clip, clip);
      s += std::max(huber(ret[r] - cur[r]), huber(ret[r] - vc));
    }
    return c.value_coef * s / rows;
  };
  CriticStats st = critic.compute_gradients(in.data(), rows, ret.data(), old.data());
  EXPECT_NEAR(st.value_loss, loss(), 1e-5);
  expect_gradients_match(critic.params(), loss, 1e-3, 2e-2);
}

}  // namespace
}  // namespace mf::ppo
