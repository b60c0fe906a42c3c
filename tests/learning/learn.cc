#include "tests/learning/learn.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "tests/pipelines/pipeline_env.h"
#include "tools/train/evaluator.h"
#include "tools/train/train_session.h"

namespace mf::test {

std::vector<std::string> operator+(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

// Trains `file` with `sets` to the end of its schedule, then evaluates the trained weights.
Learned learn_and_evaluate(const std::string& file, const std::vector<std::string>& sets,
                           const char* label, double bar, double random_return) {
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
      static_cast<unsigned long long>(ev.value()->pipeline().seed), bar, random_return,
      bar - random_return, out.mean - bar);
  return out;
}

}  // namespace mf::test
