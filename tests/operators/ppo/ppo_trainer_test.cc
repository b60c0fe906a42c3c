// Tests of the plain training loop: determinism, thread-count independence, exact resume.
#include <gtest/gtest.h>

#include <cstring>
#include <vector>

#include "operators/ppo/trainer.h"

namespace mf::ppo {
namespace {

TrainConfig tiny(CriticKind kind) {
  TrainConfig c;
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

std::vector<float> all_params(PpoTrainer& t) {
  std::vector<float> v(t.actor().params().values(),
                       t.actor().params().values() + t.actor().params().size());
  v.insert(v.end(), t.critic().params().values(),
           t.critic().params().values() + t.critic().params().size());
  return v;
}

std::vector<double> returns_of(const TrainResult& r) {
  std::vector<double> v;
  for (const auto& e : r.episodes) v.push_back(e.raw_return);
  for (const auto& it : r.iterations) {
    v.push_back(it.actor.policy_loss);
    v.push_back(it.critic.value_loss);
  }
  return v;
}

TEST(TrainPpo, SameSeedGivesIdenticalNumbers) {
  for (CriticKind kind : {CriticKind::kCentralised, CriticKind::kIndependent}) {
    TrainConfig c = tiny(kind);
    TrainResult a = train_ppo(c), b = train_ppo(c);
    EXPECT_EQ(returns_of(a), returns_of(b));
    c.seed = 10;
    TrainResult d = train_ppo(c);
    EXPECT_NE(returns_of(a), returns_of(d));
  }
}

TEST(TrainPpo, TwoThreadsGiveBitwiseTheSameResultAsOne) {
  TrainConfig c = tiny(CriticKind::kCentralised);
  TrainResult one = train_ppo(c);
  c.threads = 2;
  TrainResult two = train_ppo(c);
  EXPECT_EQ(returns_of(one), returns_of(two));
}

TEST(TrainPpo, CountsStepsAndEpisodes) {
  TrainConfig c = tiny(CriticKind::kIndependent);
  c.eval_episodes = 30;
  c.eval_envs = 16;
  TrainResult r = train_ppo(c);
  EXPECT_EQ(r.episodes.size(), 3u * 24u);
  EXPECT_EQ(r.env_steps, 3 * 24 * 10);
  EXPECT_EQ(r.gradient_steps, 3 * 2 * 2);
  ASSERT_EQ(r.eval.size(), 30u);
  for (const auto& e : r.eval) EXPECT_EQ(e.steps, 10);
}

TEST(PpoTrainer, ResumesExactlyFromASavedState) {
  TrainConfig c = tiny(CriticKind::kCentralised);
  PpoTrainer straight(c);
  for (int i = 0; i < 3; ++i) straight.iterate();

  PpoTrainer first(c);
  first.iterate();
  first.iterate();
  StateDict d;
  first.save_state(d);
  TrainConfig other = c;
  other.seed = c.seed;  // the seed is configuration, not state
  PpoTrainer resumed(other);
  ASSERT_TRUE(resumed.load_state(d).ok());
  EXPECT_EQ(resumed.iteration(), 2);
  resumed.iterate();
  EXPECT_EQ(all_params(straight), all_params(resumed));
}

TEST(PpoTrainer, EvaluationIsGreedyAndUsesItsOwnStreams) {
  TrainConfig c = tiny(CriticKind::kIndependent);
  PpoTrainer t(c);
  auto a = t.evaluate(20);
  auto b = t.evaluate(20);
  ASSERT_EQ(a.size(), 20u);
  for (size_t i = 0; i < a.size(); ++i) EXPECT_EQ(a[i].raw_return, b[i].raw_return);
  // Training episode 0 starts from a different state than evaluation episode 0.
  std::vector<metrics::EpisodeMetrics> train_eps;
  t.iterate(&train_eps);
  EXPECT_NE(train_eps[0].raw_return, a[0].raw_return);
}

TEST(TrainConfig, CheckRejectsBadValues) {
  TrainConfig c;
  EXPECT_EQ(c.check(), "");
  c.curriculum = R"({"episodes": 10, "coverage_threshold": [0.5, 0.15]})";
  EXPECT_NE(c.check().find("local_ratio"), std::string::npos);
  c.curriculum.clear();
  c.envs = 0;
  EXPECT_NE(c.check().find("envs"), std::string::npos);
}

}  // namespace
}  // namespace mf::ppo
