// The evaluation protocol end to end (tools/train/evaluator.h on the shipped pipelines; that
// trained pipelines beat random under it is tests/learning): evaluations are repeatable and
// thread-count independent; evaluation streams are disjoint from training; bad evaluation
// sections are diagnosed with pointers; the reference policies evaluate to their known levels;
// `marlflow bench train --json` ends with a parseable summary line.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "graph/testing/matchers.h"
#include "operators/env/env_ops.h"
#include "tests/pipelines/pipeline_env.h"
#include "tools/train/checkpoint.h"
#include "tools/train/evaluator.h"
#include "tools/train/run_dir.h"
#include "tools/train/train_session.h"

namespace mf::test {
namespace {

using train::EvalOptions;
using train::EvalResult;
using train::Evaluator;

constexpr double kRandomReturn25 = -26.30;  // per agent, 25 steps (docs/results.md, targets.md)
constexpr double kRandomReturn25Se = 0.25;  // its standard error (1000 episodes)

EvalOptions eval_options(int episodes = 0, std::optional<int> threads = std::nullopt) {
  EvalOptions o;
  o.episodes = episodes;
  o.threads = threads;
  o.load_plugin = PipelineEnv::get().loader.pipeline_hook();
  return o;
}

std::unique_ptr<Evaluator> make_evaluator(const Pipeline& p, const EvalOptions& o) {
  auto ev = Evaluator::create(p, PipelineEnv::get().registry, o);
  EXPECT_TRUE(ev.ok()) << ev.status().message();
  return ev.ok() ? std::move(ev).value() : nullptr;
}

std::unique_ptr<Runtime> trained_runtime(const LoadResult& r) {
  EXPECT_TRUE(r.ok()) << diagnostics_text(r);
  if (!r.ok()) return nullptr;
  auto rt = Runtime::create(r.pipeline);
  EXPECT_TRUE(rt.ok()) << rt.status().message();
  if (!rt.ok()) return nullptr;
  Status s = rt.value()->run_schedule();
  EXPECT_TRUE(s.ok()) << s.message();
  return std::move(rt).value();
}

double standard_error(const EvalResult& r, const std::string& metric) {
  const train::MetricStats& s = r.metrics.at(metric);
  return s.std / std::sqrt(static_cast<double>(s.n));
}

bool same_episodes(const EvalResult& a, const EvalResult& b) {
  if (a.episodes.size() != b.episodes.size()) return false;
  for (size_t i = 0; i < a.episodes.size(); ++i)
    for (metrics::Metric m : metrics::all_metrics())
      if (metrics::metric_value(a.episodes[i], m) != metrics::metric_value(b.episodes[i], m))
        return false;
  return true;
}

TEST(Evaluation, RepeatedEvaluationsOfTheSameWeightsAreIdentical) {
  LoadResult r = load_shipped("mappo_smoke.json");
  auto rt = trained_runtime(r);
  ASSERT_NE(rt, nullptr);
  auto ev = make_evaluator(*r.pipeline, eval_options(30));
  ASSERT_NE(ev, nullptr);
  auto a = ev->evaluate(*rt);
  ASSERT_TRUE(a.ok()) << a.status().message();
  auto b = ev->evaluate(*rt);
  ASSERT_TRUE(b.ok()) << b.status().message();
  ASSERT_EQ(a.value().episodes.size(), 30u);
  EXPECT_TRUE(same_episodes(a.value(), b.value()));
  // The same from a state dict (what a checkpoint holds).
  StateDict state;
  ASSERT_TRUE(rt->save_state(state).ok());
  auto c = ev->evaluate(state);
  ASSERT_TRUE(c.ok()) << c.status().message();
  EXPECT_TRUE(same_episodes(a.value(), c.value()));
  // Evaluating did not touch the trained runtime: its actor is unchanged.
  StateDict actor_before, actor_after;
  ASSERT_TRUE(rt->resource("actor")->save_state(actor_before).ok());
  ASSERT_TRUE(ev->evaluate(*rt).ok());
  ASSERT_TRUE(rt->resource("actor")->save_state(actor_after).ok());
  ASSERT_FALSE(actor_before.tensors.empty());
  for (const auto& [k, t] : actor_before.tensors)
    EXPECT_TRUE(t.bitwise_equal(actor_after.tensors.at(k))) << k;
  // Other weights give other numbers (the comparison can fail).
  LoadResult r2 = load_shipped("mappo_smoke.json", {"seed=2"});
  auto rt2 = trained_runtime(r2);
  ASSERT_NE(rt2, nullptr);
  auto d = ev->evaluate(*rt2);
  ASSERT_TRUE(d.ok()) << d.status().message();
  EXPECT_FALSE(same_episodes(a.value(), d.value()));
  // A state without the carried resource is refused.
  StateDict empty;
  EXPECT_FALSE(ev->evaluate(empty).ok());
}

TEST(Evaluation, OneAndTwoThreadsGiveIdenticalNumbers) {
  LoadResult r = load_shipped("ippo_smoke.json");
  auto rt = trained_runtime(r);
  ASSERT_NE(rt, nullptr);
  auto one = make_evaluator(*r.pipeline, eval_options(0, 1));
  auto two = make_evaluator(*r.pipeline, eval_options(0, 2));
  ASSERT_NE(one, nullptr);
  ASSERT_NE(two, nullptr);
  EXPECT_EQ(one->runtime().threads(), 1);
  EXPECT_EQ(two->runtime().threads(), 2);
  auto a = one->evaluate(*rt);
  auto b = two->evaluate(*rt);
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_EQ(a.value().episodes.size(), 100u);
  EXPECT_TRUE(same_episodes(a.value(), b.value()));
}

// Initial agent and landmark positions of every env after each reset of `episodes` episodes.
std::vector<std::vector<double>> initial_states(const std::shared_ptr<const Pipeline>& p,
                                                int64_t episodes) {
  std::vector<std::vector<double>> out;
  auto made = Runtime::create(p);
  EXPECT_TRUE(made.ok()) << made.status().message();
  if (!made.ok()) return out;
  Runtime& rt = *made.value();
  auto* env = dynamic_cast<SimpleSpreadResource*>(rt.resource("env"));
  EXPECT_NE(env, nullptr);
  if (env == nullptr) return out;
  for (int64_t e = 0; e < episodes; ++e) {
    EXPECT_TRUE(rt.run_graph("reset", e, 0).ok());
    const env::SpreadState s = env->env().save_state();
    const size_t per = static_cast<size_t>(s.agents) * 2;
    for (int i = 0; i < s.envs; ++i) {
      std::vector<double> v(s.agent_pos.begin() + static_cast<long>(i * per),
                            s.agent_pos.begin() + static_cast<long>((i + 1) * per));
      v.insert(v.end(), s.landmark_pos.begin() + static_cast<long>(i * per),
               s.landmark_pos.begin() + static_cast<long>((i + 1) * per));
      out.push_back(std::move(v));
    }
  }
  return out;
}

TEST(Evaluation, EpisodesStartFromStatesNoTrainingEpisodeOfTheSeedStartsFrom) {
  LoadResult r = load_shipped("mappo_smoke.json");
  ASSERT_TRUE(r.ok()) << diagnostics_text(r);
  const Pipeline& p = *r.pipeline;
  EXPECT_NE(train::evaluation_seed(p.seed), p.seed);
  const auto training = initial_states(r.pipeline, p.schedule.episodes);
  ASSERT_EQ(training.size(), 8u * 4u);
  std::set<std::vector<double>> seen(training.begin(), training.end());

  auto ev = make_evaluator(p, eval_options());
  ASSERT_NE(ev, nullptr);
  EXPECT_EQ(ev->pipeline().seed, train::evaluation_seed(p.seed));
  const auto evaluation =
      initial_states(std::make_shared<Pipeline>(ev->pipeline()), ev->layout().schedule_episodes);
  ASSERT_EQ(evaluation.size(), 100u);
  for (const auto& s : evaluation) EXPECT_EQ(seen.count(s), 0u);

  // The check can fail: the same derivation with the training seed repeats training episode 0.
  LoadOptions lo;
  lo.load_plugin = PipelineEnv::get().loader.pipeline_hook();
  auto same = train::load_evaluation_pipeline(p, PipelineEnv::get().registry, 0, p.seed, lo);
  ASSERT_TRUE(same.ok()) << diagnostics_text(same);
  const auto repeated = initial_states(same.pipeline, 1);
  ASSERT_EQ(repeated.size(), 100u);
  EXPECT_EQ(repeated[0], training[0]);
}

LoadResult load_with_section_edit(const std::string& file,
                                  const std::function<void(nlohmann::json&)>& edit) {
  LoadResult base = load_shipped(file);
  EXPECT_TRUE(base.ok()) << diagnostics_text(base);
  nlohmann::json j = base.merged;
  edit(j["evaluation"]);
  return load_pipeline_json(j, PipelineEnv::get().registry, shipped_options(), "edited.json");
}

TEST(Evaluation, BadSectionsOfShippedPipelinesAreDiagnosedWithPointers) {
  using testing::HasDiagnostic;
  auto a =
      load_with_section_edit("mappo_smoke.json", [](nlohmann::json& e) { e["carry"] = {"actr"}; });
  EXPECT_TRUE(HasDiagnostic(a.diagnostics, "/evaluation/carry/0", "unknown resource 'actr'"));
  auto b = load_with_section_edit("mappo_smoke.json", [](nlohmann::json& e) {
    e["set"].erase("graphs.step.act.params.greedy");
    e["set"]["graphs.step.actor.params.greedy"] = true;
  });
  EXPECT_TRUE(HasDiagnostic(b.diagnostics, "/evaluation/set/graphs.step.actor.params.greedy",
                            "no element with id 'actor' (ids: observe, act, value, step"));
  auto c = load_with_section_edit("ippo_smoke.json", [](nlohmann::json& e) {
    e["set"]["graphs.step.act.params.greedy"] = "yes";
  });
  EXPECT_TRUE(HasDiagnostic(c.diagnostics, "/evaluation/set/graphs.step.act.params.greedy",
                            "bad value for parameter 'greedy'"));
  auto d = load_with_section_edit(
      "random.json", [](nlohmann::json& e) { e["envs"] = "resources.env.params.agent"; });
  EXPECT_TRUE(HasDiagnostic(d.diagnostics, "/evaluation/envs", "env count"));
  auto f = load_with_section_edit("oracle.json", [](nlohmann::json& e) {
    e["schedule"] = {{"episode", {"reset", "evaluate"}}};
  });
  EXPECT_TRUE(HasDiagnostic(f.diagnostics, "/evaluation/schedule/episode/1", "unknown graph"));
}

TEST(Evaluation, RandomPolicyEvaluatesToTheKnownReturn) {
  LoadResult r = load_shipped("random.json", {"resources.env.params.max_cycles=25"});
  ASSERT_TRUE(r.ok()) << diagnostics_text(r);
  auto rt = Runtime::create(r.pipeline);  // nothing trained, nothing carried
  ASSERT_TRUE(rt.ok());
  auto ev = make_evaluator(*r.pipeline, eval_options(400));
  ASSERT_NE(ev, nullptr);
  EXPECT_EQ(ev->layout().envs, 100);
  EXPECT_EQ(ev->layout().schedule_episodes, 4);
  auto res = ev->evaluate(*rt.value());
  ASSERT_TRUE(res.ok()) << res.status().message();
  const train::MetricStats& s = res.value().metrics.at("raw_return");
  EXPECT_EQ(s.n, 400);
  const double se = std::hypot(standard_error(res.value(), "raw_return"), kRandomReturn25Se);
  std::printf("random, 400 evaluation episodes of 25 steps: raw_return %.2f ± %.2f (se %.2f)\n",
              s.mean, s.std, standard_error(res.value(), "raw_return"));
  EXPECT_NEAR(s.mean, kRandomReturn25, 4 * se);
}

TEST(Evaluation, OraclePolicyCoversTheLandmarks) {
  LoadResult r = load_shipped("oracle.json");
  ASSERT_TRUE(r.ok()) << diagnostics_text(r);
  auto rt = Runtime::create(r.pipeline);
  ASSERT_TRUE(rt.ok());
  auto ev = make_evaluator(*r.pipeline, eval_options());
  ASSERT_NE(ev, nullptr);
  auto res = ev->evaluate(*rt.value());
  ASSERT_TRUE(res.ok()) << res.status().message();
  const train::MetricStats& s = res.value().metrics.at("landmarks_covered");
  std::printf("oracle, 100 evaluation episodes of 75 steps: landmarks_covered %.3f ± %.3f\n",
              s.mean, s.std);
  EXPECT_EQ(s.n, 100);
  EXPECT_EQ(res.value().episodes[0].steps, 75);
  EXPECT_GE(s.mean, 0.9);
}

TEST(Evaluation, FormsListEveryMetric) {
  LoadResult r = load_shipped("random.json", {"resources.env.params.max_cycles=5"});
  ASSERT_TRUE(r.ok()) << diagnostics_text(r);
  auto rt = Runtime::create(r.pipeline);
  ASSERT_TRUE(rt.ok());
  auto ev = make_evaluator(*r.pipeline, eval_options(3));
  ASSERT_NE(ev, nullptr);
  auto res = ev->evaluate(*rt.value());
  ASSERT_TRUE(res.ok()) << res.status().message();
  const auto j = train::eval_json(res.value());
  EXPECT_EQ(j["episodes"], 3);
  ASSERT_EQ(j["metrics"].size(), static_cast<size_t>(metrics::kMetricCount));
  EXPECT_EQ(j["metrics"].begin().key(), "raw_return");
  EXPECT_EQ(j["metrics"]["raw_return"]["n"], 3);
  const std::string csv = train::eval_csv(res.value());
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 4);
  EXPECT_EQ(csv.rfind("episode,raw_return,team_return,", 0), 0u);
  const std::string table = train::format_eval_table(res.value(), "random");
  EXPECT_NE(table.find("landmarks_covered"), std::string::npos);
}

// Runs a marlflow command line; returns its stdout (stderr passes through) and exit status.
std::string run_marlflow(const std::string& args, int* status) {
  const std::string cmd =
      "MARLFLOW_PLUGIN_PATH=" MF_ALGO_PLUGIN_DIR " " MF_BINARY_DIR "/tools/marlflow " + args;
  std::string out;
  FILE* p = popen(cmd.c_str(), "r");
  if (p == nullptr) {
    *status = -1;
    return out;
  }
  char buf[4096];
  size_t n = 0;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  *status = pclose(p);
  return out;
}

std::string last_line(const std::string& text) {
  std::string t = text;
  while (!t.empty() && t.back() == '\n') t.pop_back();
  const size_t nl = t.rfind('\n');
  return nl == std::string::npos ? t : t.substr(nl + 1);
}

TEST(EvalCommand, EvaluatesTheNewestCheckpointOfARunDirectory) {
  namespace fs = std::filesystem;
  LoadResult r = load_shipped("mappo_smoke.json");
  ASSERT_TRUE(r.ok()) << diagnostics_text(r);
  auto session = train::TrainSession::create(r.pipeline);
  ASSERT_TRUE(session.ok()) << session.status().message();
  for (int e = 0; e < 2; ++e) ASSERT_TRUE(session.value()->run_episode().ok());
  const fs::path dir = fs::path(MF_BINARY_DIR) / "tests" / "eval_command_run";
  fs::remove_all(dir);
  fs::create_directories(dir / "checkpoints");
  std::ofstream(dir / "pipeline.json") << r.pipeline->canonical.dump(2);
  auto run = train::RunDirectory::open(dir.string());
  ASSERT_TRUE(run.ok()) << run.status().message();
  const std::string ckpt = run->checkpoint_path(2);
  ASSERT_TRUE(session.value()->save_checkpoint(ckpt).ok());
  ASSERT_TRUE(run->commit_checkpoint(ckpt).ok());

  int status = 0;
  const std::string out = run_marlflow("eval " + dir.string() + " --episodes 20 --json", &status);
  ASSERT_EQ(status, 0) << out;
  const auto j = nlohmann::json::parse(last_line(out));
  EXPECT_EQ(j["episodes"], 20);
  EXPECT_EQ(j["checkpoint"], ckpt);
  // The same numbers as evaluating the checkpoint in process.
  auto state = train::read_checkpoint(ckpt);
  ASSERT_TRUE(state.ok()) << state.status().message();
  auto ev = make_evaluator(*r.pipeline, eval_options(20));
  ASSERT_NE(ev, nullptr);
  auto res = ev->evaluate(state.value());
  ASSERT_TRUE(res.ok()) << res.status().message();
  for (const auto& name : res.value().names)
    EXPECT_EQ(j["metrics"][name]["mean"].get<double>(), res.value().metrics.at(name).mean) << name;
  std::ifstream csv(dir / "eval.csv");
  ASSERT_TRUE(csv.good());
  std::string line;
  int lines = 0;
  while (std::getline(csv, line)) ++lines;
  EXPECT_EQ(lines, 21);
  EXPECT_TRUE(fs::exists(dir / "eval.json"));
  // Without a checkpoint it fails with a message.
  fs::remove(dir / "checkpoints" / "LATEST");
  (void)run_marlflow("eval " + dir.string() + " 2>/dev/null", &status);
  EXPECT_NE(status, 0);
}

TEST(BenchTrainCommand, JsonSmokeRunEndsWithOneParseableLine) {
  int status = 0;
  const std::string out =
      run_marlflow("bench train " MF_SOURCE_DIR
                   "/pipelines/mappo_smoke.json --threads-list 1,2 --check-every 2 --target -1000 "
                   "--eval-episodes 10 --json",
                   &status);
  ASSERT_EQ(status, 0) << out;
  const auto j = nlohmann::json::parse(last_line(out));
  EXPECT_EQ(j["bench"], "train");
  EXPECT_EQ(j["eval_episodes"], 10);
  ASSERT_EQ(j["runs"].size(), 2u);
  for (const auto& run : j["runs"]) {
    for (const char* k : {"threads", "env_steps_per_s", "time_to_return_s", "episodes_to_return",
                          "peak_rss_mb", "final_return", "env_steps", "train_s"})
      EXPECT_TRUE(run.contains(k)) << k;
    EXPECT_EQ(run["env_steps"], 8 * 4 * 25);  // 8 envs x 4 schedule episodes x 25 steps
    EXPECT_EQ(run["evaluations"], 2);         // after episodes 2 and 4
    EXPECT_EQ(run["episodes_to_return"], 2);  // any return beats -1000 at the first check
  }
  EXPECT_EQ(j["runs"][0]["final_return"], j["runs"][1]["final_return"]);  // thread-independent
  EXPECT_TRUE(j.contains("scaling"));
}

// --repeat R: R interleaved rounds of the thread list, each thread count summarised by the median
// and the best of its rounds, and the scaling from each.
TEST(BenchTrainCommand, RepeatRunsInterleavedRoundsAndSummarisesEachThreadCount) {
  int status = 0;
  const std::string out =
      run_marlflow("bench train " MF_SOURCE_DIR
                   "/pipelines/mappo_smoke.json --threads-list 1,2 --repeat 3 --check-every 0 "
                   "--eval-episodes 4 --json",
                   &status);
  ASSERT_EQ(status, 0) << out;
  const auto j = nlohmann::json::parse(last_line(out));
  EXPECT_EQ(j["repeat"], 3);
  ASSERT_EQ(j["runs"].size(), 6u);
  std::map<int, std::vector<double>> rates;
  for (size_t i = 0; i < 6; ++i) {
    const auto& run = j["runs"][i];
    EXPECT_EQ(run["threads"], i % 2 == 0 ? 1 : 2) << i;  // 1, 2, 1, 2, 1, 2
    EXPECT_EQ(run["round"], static_cast<int>(i / 2) + 1) << i;
    EXPECT_EQ(run["final_return"], j["runs"][0]["final_return"]) << i;  // every run the same bits
    rates[run["threads"].get<int>()].push_back(run["env_steps_per_s"].get<double>());
  }
  ASSERT_EQ(j["by_threads"].size(), 2u);
  for (const auto& b : j["by_threads"]) {
    std::vector<double> v = rates[b["threads"].get<int>()];
    std::sort(v.begin(), v.end());
    EXPECT_EQ(b["rounds"], 3);
    EXPECT_DOUBLE_EQ(b["median_env_steps_per_s"].get<double>(), v[1]);
    EXPECT_DOUBLE_EQ(b["best_env_steps_per_s"].get<double>(), v[2]);
  }
  EXPECT_DOUBLE_EQ(j["scaling"].get<double>(),
                   j["by_threads"][1]["median_env_steps_per_s"].get<double>() /
                       j["by_threads"][0]["median_env_steps_per_s"].get<double>());
  EXPECT_DOUBLE_EQ(j["scaling_best"].get<double>(),
                   j["by_threads"][1]["best_env_steps_per_s"].get<double>() /
                       j["by_threads"][0]["best_env_steps_per_s"].get<double>());
  // Out of range: refused before any child runs.
  (void)run_marlflow(
      "bench train " MF_SOURCE_DIR "/pipelines/mappo_smoke.json --repeat 0 2>/dev/null", &status);
  EXPECT_NE(status, 0);
}

}  // namespace
}  // namespace mf::test
