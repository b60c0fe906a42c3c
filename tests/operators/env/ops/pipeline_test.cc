// The shipped reference pipelines (pipelines/oracle.json, pipelines/random.json) end to end:
// a test of the wiring (actions reach the env, the curriculum reaches env and shaping, metrics
// reach the log), of determinism over thread counts and of row blocks that do not divide E.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "graph/runtime.h"
#include "operators/curriculum/shaping.h"
#include "operators/metrics/statistics.h"
#include "tests/operators/env/ops/ops_test_util.h"

namespace mf {
namespace {

using testing::ops_registry;
using testing::source_path;

struct PipelineRun {
  std::unique_ptr<Runtime> runtime;
  const EpisodeLogResource* log = nullptr;
};

// Loads a shipped pipeline with --set style overrides and runs its whole schedule.
PipelineRun run_pipeline(const std::string& file, const std::vector<std::string>& sets,
                         std::optional<int> threads = std::nullopt) {
  LoadOptions opt;
  opt.threads = threads;
  for (const auto& s : sets) {
    Override o;
    EXPECT_TRUE(parse_override(s, &o)) << s;
    opt.sets.push_back(o);
  }
  LoadResult r = load_pipeline_file(source_path(file), ops_registry(), opt);
  EXPECT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
  PipelineRun run;
  if (!r.ok()) return run;
  auto rt = Runtime::create(r.pipeline);
  EXPECT_TRUE(rt.ok()) << rt.status().message();
  if (!rt.ok()) return run;
  run.runtime = std::move(rt.value());
  Status st = run.runtime->run_schedule();
  EXPECT_TRUE(st.ok()) << st.message();
  run.log = dynamic_cast<const EpisodeLogResource*>(run.runtime->resource("log"));
  return run;
}

metrics::Summary column(const EpisodeLogResource& log, const std::string& name) {
  const int c = log.column_index(name);
  EXPECT_GE(c, 0) << name;
  std::vector<double> v;
  for (int64_t r = 0; r < log.num_rows(); ++r) v.push_back(log.row(r)[c]);
  return metrics::summarize(v);
}

// 50 envs x 4 schedule episodes = 200 single-env episodes of 75 steps.
const std::vector<std::string> kBudget = {"resources.env.params.envs=50", "schedule.episodes=4"};

TEST(ReferencePipelines, OracleCoversLandmarks) {
  PipelineRun run = run_pipeline("pipelines/oracle.json", kBudget);
  ASSERT_NE(run.log, nullptr);
  ASSERT_EQ(run.log->num_rows(), 200);
  EXPECT_EQ(column(*run.log, "env_steps").mean, 75.0);
  const metrics::Summary cov = column(*run.log, "landmarks_covered_tau");
  EXPECT_GE(cov.mean, 0.9);
  EXPECT_LT(column(*run.log, "min_landmark_distance").mean, 0.1);
  // Curriculum values in force are logged: the final ones.
  EXPECT_NEAR(column(*run.log, "local_ratio").mean, 0.5, 1e-12);
  EXPECT_NEAR(column(*run.log, "coverage_threshold").mean, 0.15, 1e-12);
  // Shaping was applied: the shaped return is far above the raw one for a covering policy.
  EXPECT_GT(column(*run.log, "shaped_return").mean, column(*run.log, "raw_return").mean + 100.0);
  // Rows in (episode, env) order.
  for (int64_t r = 0; r < run.log->num_rows(); ++r) {
    EXPECT_EQ(run.log->row(r)[0], static_cast<double>(r / 50));
    EXPECT_EQ(run.log->row(r)[1], static_cast<double>(r % 50));
  }
}

TEST(ReferencePipelines, RandomDoesNotCoverLandmarks) {
  PipelineRun run = run_pipeline("pipelines/random.json", kBudget);
  ASSERT_NE(run.log, nullptr);
  ASSERT_EQ(run.log->num_rows(), 200);
  EXPECT_LT(column(*run.log, "landmarks_covered_tau").mean, 0.1);
  EXPECT_GT(column(*run.log, "min_landmark_distance").mean, 0.5);
}

// The env starts at local_ratio 1.0; curriculum.decay must bring the final 0.5 into env.step's
// rewards, and shape_reward must use tau = 0.15 (not the initial 0.5).
TEST(ReferencePipelines, CurriculumReachesEnvAndShaping) {
  PipelineRun run =
      run_pipeline("pipelines/oracle.json", {"resources.env.params.envs=5", "schedule.episodes=1",
                                             "resources.env.params.local_ratio=1.0"});
  ASSERT_NE(run.runtime, nullptr);
  const Tensor& reward = run.runtime->output("step", "step", "reward")->tensor;
  const Tensor& global = run.runtime->output("step", "step", "global_reward")->tensor;
  const Tensor& local = run.runtime->output("step", "step", "local_reward")->tensor;
  const Tensor& nearest = run.runtime->output("step", "step", "nearest")->tensor;
  const Tensor& shaped = run.runtime->output("step", "shape", "shaped")->tensor;
  const int n = 3;
  for (int e = 0; e < 5; ++e) {
    std::vector<double> d(static_cast<size_t>(n));
    for (int l = 0; l < n; ++l) d[static_cast<size_t>(l)] = nearest.f32()[e * n + l];
    const double bonus = curriculum::shaping_bonus(d.data(), n, 0.15, {});
    for (int i = 0; i < n; ++i) {
      const double mixed = 0.5 * global.f32()[e] + 0.5 * local.f32()[e * n + i];
      EXPECT_NEAR(reward.f32()[e * n + i], mixed, 1e-5) << "env " << e << " agent " << i;
      EXPECT_NEAR(shaped.f32()[e * n + i], reward.f32()[e * n + i] + bonus, 1e-4);
    }
  }
}

std::vector<double> log_bytes(const EpisodeLogResource& log) {
  std::vector<double> v;
  for (int64_t r = 0; r < log.num_rows(); ++r)
    v.insert(v.end(), log.row(r), log.row(r) + log.columns().size());
  return v;
}

bool bitwise_equal(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
}

// 1 vs 2 threads, and row blocks of 7 (50 = 7 * 7 + 1) vs one block: the same log, bit for bit.
TEST(ReferencePipelines, LogIsBitwiseIdenticalOverThreadsAndBlocks) {
  for (const char* file : {"pipelines/oracle.json", "pipelines/random.json"}) {
    const std::vector<std::string> small = {"resources.env.params.envs=50", "schedule.episodes=1",
                                            "resources.env.params.max_cycles=25"};
    std::vector<std::string> blocked = small;
    blocked.push_back("block_rows=7");
    PipelineRun a = run_pipeline(file, small, 1);
    PipelineRun b = run_pipeline(file, blocked, 2);
    PipelineRun c = run_pipeline(file, small, 2);
    ASSERT_TRUE(a.log && b.log && c.log);
    ASSERT_EQ(a.log->num_rows(), 50);
    const auto ra = log_bytes(*a.log), rb = log_bytes(*b.log), rc = log_bytes(*c.log);
    EXPECT_TRUE(bitwise_equal(ra, rb)) << file << ": threads 1 vs 2 with block_rows 7";
    EXPECT_TRUE(bitwise_equal(ra, rc)) << file << ": threads 1 vs 2";
  }
}

TEST(ReferencePipelines, SummaryTableListsEveryMetric) {
  PipelineRun run =
      run_pipeline("pipelines/random.json", {"resources.env.params.envs=4", "schedule.episodes=1"});
  ASSERT_NE(run.runtime, nullptr);
  const std::string t = format_runtime_reports(*run.runtime);
  for (const char* m : {"raw_return", "team_return", "shaped_return", "min_landmark_distance",
                        "mean_landmark_distance", "landmarks_covered", "landmarks_covered_tau",
                        "collision_rate", "collisions", "env_steps", "local_ratio"})
    EXPECT_NE(t.find(std::string("| ") + m + " |"), std::string::npos) << m << "\n" << t;
  EXPECT_NE(t.find("n = 4"), std::string::npos) << t;
}

// Runtime state (env, curriculum, episode log) saved at an episode boundary (where checkpoints
// are taken) and loaded into a fresh runtime continues exactly like the original. The per-episode
// operator state (accumulator sums, oracle assignment) restarts at step 0 and is not saved.
TEST(ReferencePipelines, StateSavedAtEpisodeBoundaryResumesBitwise) {
  LoadOptions opt;
  for (const char* s :
       {"resources.env.params.envs=6", "resources.env.params.max_cycles=10",
        "resources.curriculum.params.mode=train", "resources.curriculum.params.episodes=3"}) {
    Override o;
    ASSERT_TRUE(parse_override(s, &o));
    opt.sets.push_back(o);
  }
  LoadResult r = load_pipeline_file(source_path("pipelines/oracle.json"), ops_registry(), opt);
  ASSERT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
  auto a = Runtime::create(r.pipeline);
  auto b = Runtime::create(r.pipeline);
  ASSERT_TRUE(a.ok() && b.ok());
  auto episode = [](Runtime& rt, int64_t ep) {
    ASSERT_TRUE(rt.run_graph("curriculum", ep, 0).ok());
    ASSERT_TRUE(rt.run_graph("reset", ep, 0).ok());
    for (int64_t t = 0; t < 10; ++t) ASSERT_TRUE(rt.run_graph("step", ep, t).ok());
  };
  episode(*a.value(), 0);
  StateDict saved;
  ASSERT_TRUE(a.value()->save_state(saved).ok());
  auto parsed = StateDict::from_json(saved.to_json());
  ASSERT_TRUE(parsed.ok()) << parsed.status().message();
  ASSERT_TRUE(b.value()->load_state(parsed.value()).ok());
  for (Runtime* rt : {a.value().get(), b.value().get()}) episode(*rt, 1);
  const auto* la = dynamic_cast<const EpisodeLogResource*>(a.value()->resource("log"));
  const auto* lb = dynamic_cast<const EpisodeLogResource*>(b.value()->resource("log"));
  ASSERT_EQ(la->num_rows(), 12);
  ASSERT_EQ(lb->num_rows(), 12);
  EXPECT_TRUE(bitwise_equal(log_bytes(*la), log_bytes(*lb)));
  // Episode 1 ran at the curriculum's episode-1 values in both.
  EXPECT_DOUBLE_EQ(lb->row(11)[la->column_index("local_ratio")], 1.0 + (0.5 - 1.0) / 3.0);
}

// Extra (e.g. exploration coefficient) columns: any metrics record wired into 'extra' is logged.
TEST(ReferencePipelines, ExtraMetricsBecomeLogColumns) {
  auto j = testing::read_json_file(source_path("pipelines/random.json"));
  ASSERT_TRUE(j.has_value());
  auto& nodes = (*j)["graphs"]["step"];
  // random.json lists only its differences from reference_base.json; nodes merge by id, so
  // this adds 'coef' and wires one more input of the base's 'accumulate'.
  nodes.push_back({{"id", "coef"}, {"op", "core.stats"}, {"in", {{"x", "step.reward"}}}});
  nodes.push_back({{"id", "accumulate"}, {"in", {{"extra", "coef.metrics"}}}});
  LoadOptions opt;
  for (const char* s : {"resources.env.params.envs=3", "schedule.episodes=2"}) {
    Override o;
    ASSERT_TRUE(parse_override(s, &o));
    opt.sets.push_back(o);
  }
  LoadResult r = load_pipeline_json(*j, ops_registry(), opt, "", source_path("pipelines"));
  ASSERT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
  auto rt = Runtime::create(r.pipeline);
  ASSERT_TRUE(rt.ok()) << rt.status().message();
  ASSERT_TRUE(rt.value()->run_schedule().ok());
  const auto* log = dynamic_cast<const EpisodeLogResource*>(rt.value()->resource("log"));
  ASSERT_NE(log, nullptr);
  ASSERT_EQ(log->num_rows(), 6);
  const int mean = log->column_index("mean");
  ASSERT_GE(mean, 0);
  EXPECT_EQ(log->columns().back(), "sum");
  // The value at the truncating step: the mean reward of that step over every env and agent.
  const Tensor& reward = rt.value()->output("step", "step", "reward")->tensor;
  double m = 0.0;
  for (int64_t i = 0; i < reward.numel(); ++i) m += reward.f32()[i];
  m /= static_cast<double>(reward.numel());
  EXPECT_DOUBLE_EQ(log->row(5)[mean], m);
  EXPECT_LT(m, 0.0);
}

}  // namespace
}  // namespace mf
