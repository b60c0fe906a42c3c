// Learning tests through the graph: the shipped MAPPO and IPPO pipelines, trained in process by
// train::TrainSession (the loop `marlflow train` runs) and evaluated greedily by train::Evaluator
// (the pipeline's evaluation section: 100 episodes of 25 steps from an evaluation seed whose
// resets no training episode starts from), must beat the uniform random policy's raw return by 5
// per agent; the same runs with learning rate 0 (`--set`) must not, so the tests can fail.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "tests/pipelines/pipeline_env.h"
#include "tools/train/evaluator.h"
#include "tools/train/train_session.h"

namespace mf::test {
namespace {

// Uniform random policy, N = 3, 25 steps, local_ratio 0.5, 1000 episodes (design/targets.md).
constexpr double kRandomReturn25 = -26.30;
constexpr double kMargin = 5.0;
constexpr double kBar = kRandomReturn25 + kMargin;

// 32 envs x 250 schedule episodes x 25 steps = 200,000 env steps (EPyMARL's 200k-step budget),
// 5 epochs x 4 minibatches, raw reward at local_ratio 0.5, constant learning rate, seed 1.
// mappo_learn.json is that cut of mappo_converge.json; IPPO gets the same cut of
// ippo_converge.json through overrides (there is no shipped ippo_learn.json).
const std::vector<std::string> kIppoLearn = {
    "schedule.episodes=250", "resources.curriculum.params.episodes=250",
    "resources.actor.params.lr_decay_episodes=0", "resources.critic.params.lr_decay_episodes=0"};
const std::vector<std::string> kFrozen = {"resources.actor.params.lr=0",
                                          "resources.critic.params.lr=0"};

std::vector<std::string> operator+(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

struct Learned {
  bool ok = false;
  int64_t env_steps = 0;
  int64_t episodes = 0;  // evaluation episodes
  double mean = 0, se = 0;
};

// Trains `file` with `sets` to the end of its schedule, then evaluates the trained weights.
Learned learn_and_evaluate(const std::string& file, const std::vector<std::string>& sets,
                           const char* label) {
  Learned out;
  LoadResult r = load_shipped(file, sets);
  EXPECT_TRUE(r.ok()) << diagnostics_text(r);
  if (!r.ok()) return out;
  train::SessionOptions so;
  so.threads = 2;  // bitwise the same numbers as 1 thread (tests/pipelines), only faster
  auto session = train::TrainSession::create(r.pipeline, so);
  EXPECT_TRUE(session.ok()) << session.status().message();
  if (!session.ok()) return out;
  while (!session.value()->done()) {
    Status s = session.value()->run_episode();
    EXPECT_TRUE(s.ok()) << s.message();
    if (!s.ok()) return out;
  }
  train::EvalOptions eo;
  eo.load_plugin = PipelineEnv::get().loader.pipeline_hook();
  auto ev = train::Evaluator::create(*r.pipeline, PipelineEnv::get().registry, eo);
  EXPECT_TRUE(ev.ok()) << ev.status().message();
  if (!ev.ok()) return out;
  auto res = ev.value()->evaluate(session.value()->runtime());
  EXPECT_TRUE(res.ok()) << res.status().message();
  if (!res.ok()) return out;
  const train::MetricStats& s = res.value().metrics.at("raw_return");
  out.ok = true;
  out.env_steps = session.value()->counters().env_steps;
  out.episodes = s.n;
  out.mean = s.mean;
  out.se = s.std / std::sqrt(static_cast<double>(s.n));
  std::printf(
      "%s (seed %llu, %lld env steps): greedy raw_return %.2f ± %.2f (se) over %lld episodes "
      "(evaluation seed %llu); bar %.2f = random %.2f + %.1f, margin %+.2f\n",
      label, static_cast<unsigned long long>(r.pipeline->seed),
      static_cast<long long>(out.env_steps), out.mean, out.se, static_cast<long long>(s.n),
      static_cast<unsigned long long>(ev.value()->pipeline().seed), kBar, kRandomReturn25, kMargin,
      out.mean - kBar);
  return out;
}

void expect_learns(const Learned& l) {
  ASSERT_TRUE(l.ok);
  EXPECT_EQ(l.env_steps, 200000);
  EXPECT_EQ(l.episodes, 100);
  EXPECT_GT(l.mean, kBar);
  EXPECT_GT(l.mean - 4 * l.se, kRandomReturn25);  // and by more than four standard errors
}

void expect_does_not_learn(const Learned& l) {
  ASSERT_TRUE(l.ok);
  EXPECT_EQ(l.episodes, 100);
  EXPECT_FALSE(l.mean > kBar) << l.mean;
}

TEST(PpoLearning, MappoBeatsRandomByFivePerAgent) {
  expect_learns(learn_and_evaluate("mappo_learn.json", {}, "mappo_learn"));
}

TEST(PpoLearning, IppoBeatsRandomByFivePerAgent) {
  expect_learns(learn_and_evaluate("ippo_converge.json", kIppoLearn, "ippo_converge cut to 200k"));
}

TEST(PpoLearning, WithLearningRateZeroTheMarginIsNotCleared) {
  expect_does_not_learn(learn_and_evaluate("mappo_learn.json", kFrozen, "mappo_learn lr=0"));
  expect_does_not_learn(
      learn_and_evaluate("ippo_converge.json", kIppoLearn + kFrozen, "ippo cut to 200k lr=0"));
}

}  // namespace
}  // namespace mf::test
