// Each wrapper operator on its own (OperatorHarness), compared with its numeric library; contract
// and validation errors; run-time errors naming node, env and agent.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "graph/testing/matchers.h"
#include "operators/curriculum/shaping.h"
#include "operators/metrics/episode_metrics.h"
#include "operators/policy/oracle_policy.h"
#include "operators/policy/random_policy.h"
#include "tests/operators/env/ops/ops_test_util.h"

namespace mf {
namespace {

using nlohmann::json;
using testing::OperatorHarness;
using testing::ops_registry;

constexpr int kE = 7;
constexpr int kN = 3;

json env_params(int envs = kE, int max_cycles = 25) {
  return {{"agents", kN}, {"envs", envs}, {"max_cycles", max_cycles}, {"local_ratio", 0.5}};
}

SimpleSpreadResource* env_of(OperatorHarness& h) {
  return dynamic_cast<SimpleSpreadResource*>(h.runtime().resource("env"));
}

Tensor i32_tensor(const Shape& s, int32_t v) {
  Tensor t(DType::kI32, s);
  for (int64_t i = 0; i < t.numel(); ++i) t.i32()[i] = v;
  return t;
}

Tensor random_actions(int envs, uint64_t episode, uint64_t step) {
  Tensor t(DType::kI32, Shape{envs, kN});
  policy::RandomPolicy(99, kN).act_rows(episode, step, 0, envs, t.i32());
  return t;
}

TEST(EnvOps, RegistersEveryContract) {
  Registry& r = ops_registry();
  for (const char* op :
       {"env.reset", "env.observe", "env.step", "curriculum.decay", "curriculum.values",
        "curriculum.shape_reward", "metrics.accumulate", "policy.random", "policy.oracle"})
    EXPECT_NE(r.find_operator(op), nullptr) << op;
  for (const char* res : {"env.simple_spread", "curriculum.schedule", "metrics.episode_log"})
    EXPECT_NE(r.find_resource(res), nullptr) << res;
  const OperatorContract& step = r.find_operator("env.step")->contract;
  EXPECT_TRUE(step.shardable);
  EXPECT_EQ(step.find_input("actions")->shape, (std::vector<std::string>{"E", "N"}));
  EXPECT_EQ(step.find_resource("env")->access, Access::kWrite);
  const OperatorContract& obs = r.find_operator("env.observe")->contract;
  EXPECT_EQ(obs.find_output("state")->shape, (std::vector<std::string>{"E", "6*N*N"}));
  EXPECT_EQ(obs.find_resource("env")->access, Access::kRead);
}

TEST(EnvOps, ResetMatchesLibraryCounterReset) {
  OperatorHarness h("env.reset", json::object(), &ops_registry());
  h.resource("env", "env.simple_spread", env_params()).seed(5);
  ASSERT_TRUE(h.run(1).ok());
  const Tensor& ready = h.output("ready");
  ASSERT_EQ(ready.shape(), (Shape{kE}));
  for (int e = 0; e < kE; ++e) EXPECT_EQ(ready.i32()[e], 1);
  env::SpreadConfig c{kN, kE, 25, 0.5, false};
  env::SimpleSpread ref(c);
  ref.reset(5, 0);
  const env::SimpleSpread& got = env_of(h)->env();
  for (int q = 0; q < kE * kN; ++q) {
    EXPECT_EQ(got.agent_x()[q], ref.agent_x()[q]);
    EXPECT_EQ(got.landmark_y()[q], ref.landmark_y()[q]);
  }
}

TEST(EnvOps, ObserveWritesLibraryObservationsForEveryBlock) {
  OperatorHarness h("env.observe", json::object(), &ops_registry());
  h.resource("env", "env.simple_spread", env_params()).block_rows(3).threads(2);
  ASSERT_TRUE(h.build().ok());
  env_of(h)->env().reset(3, 1);
  ASSERT_TRUE(h.run(1).ok());
  std::vector<float> ref(static_cast<size_t>(kE * kN * 6 * kN));
  env_of(h)->env().observe_rows(0, kE, ref.data());
  const Tensor& obs = h.output("obs");
  ASSERT_EQ(obs.shape(), (Shape{kE, kN, 6 * kN}));
  for (size_t i = 0; i < ref.size(); ++i) ASSERT_EQ(obs.f32()[i], ref[i]) << i;
  EXPECT_EQ(h.output("state").shape(), (Shape{kE, 6 * kN * kN}));
  std::vector<float> pos(static_cast<size_t>(kE * kN * 2));
  env_of(h)->env().positions_rows(0, kE, pos.data());
  for (size_t i = 0; i < pos.size(); ++i) ASSERT_EQ(h.output("positions").f32()[i], pos[i]);
}

TEST(EnvOps, StepMatchesLibraryWithRowsNotAMultipleOfBlockRows) {
  for (int64_t block : {3, 256}) {
    OperatorHarness h("env.step", json::object(), &ops_registry());
    h.resource("env", "env.simple_spread", env_params())
        .input("actions", random_actions(kE, 0, 0))
        .block_rows(block)
        .threads(2);
    ASSERT_TRUE(h.build().ok());
    env_of(h)->env().reset(11, 0);
    env::SimpleSpread ref({kN, kE, 25, 0.5, false});
    ref.reset(11, 0);
    for (int t = 0; t < 5; ++t) {
      const Tensor a = random_actions(kE, 0, static_cast<uint64_t>(t));
      h.set_input("actions", a);
      ASSERT_TRUE(h.run(1).ok());
      ref.step(a.i32());
      for (int q = 0; q < kE * kN; ++q) {
        ASSERT_EQ(h.output("reward").f32()[q], static_cast<float>(ref.rewards()[q]));
        ASSERT_EQ(h.output("nearest").f32()[q],
                  static_cast<float>(ref.landmark_nearest_distance()[q]));
        ASSERT_EQ(h.output("local_reward").f32()[q], static_cast<float>(ref.local_reward()[q]));
      }
      for (int e = 0; e < kE; ++e) {
        ASSERT_EQ(h.output("global_reward").f32()[e], static_cast<float>(ref.global_reward()[e]));
        ASSERT_EQ(h.output("colliding_pairs").i32()[e], ref.colliding_pairs()[e]);
        ASSERT_EQ(h.output("truncated").i32()[e], 0);
      }
    }
    EXPECT_EQ(env_of(h)->env().agent_x()[kE * kN - 1], ref.agent_x()[kE * kN - 1]);
  }
}

TEST(EnvOps, StepBeforeResetNamesNodeAndEnv) {
  OperatorHarness h("env.step", json::object(), &ops_registry());
  h.resource("env", "env.simple_spread", env_params()).input("actions", i32_tensor({kE, kN}, 0));
  Status st = h.run(1);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.message().find("node 'op' (env.step)"), std::string::npos) << st.message();
  EXPECT_NE(st.message().find("env 0 has not been reset"), std::string::npos) << st.message();
}

TEST(EnvOps, OutOfRangeActionNamesNodeEnvAndAgent) {
  Tensor a = i32_tensor({kE, kN}, 1);
  a.i32()[5 * kN + 2] = 7;  // env 5, agent 2
  OperatorHarness h("env.step", json::object(), &ops_registry());
  h.resource("env", "env.simple_spread", env_params()).input("actions", a).block_rows(2);
  ASSERT_TRUE(h.build().ok());
  env_of(h)->env().reset(1, 0);
  Status st = h.run(1);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.message().find("node 'op' (env.step)"), std::string::npos) << st.message();
  EXPECT_NE(st.message().find("env 5"), std::string::npos) << st.message();
  EXPECT_NE(st.message().find("agent 2"), std::string::npos) << st.message();
  EXPECT_NE(st.message().find("7"), std::string::npos) << st.message();
}

TEST(EnvOps, NanContinuousActionIsAnErrorNamingTheEnv) {
  json p = env_params();
  p["continuous"] = true;
  Tensor a(DType::kF32, Shape{kE, kN, 5});
  a.f32()[(3 * kN + 1) * 5 + 2] = std::numeric_limits<float>::quiet_NaN();
  OperatorHarness h("env.step", json::object(), &ops_registry());
  h.resource("env", "env.simple_spread", p).input("actions_continuous", a);
  ASSERT_TRUE(h.build().ok());
  env_of(h)->env().reset(1, 0);
  Status st = h.run(1);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.message().find("env 3"), std::string::npos) << st.message();
  EXPECT_NE(st.message().find("agent 1"), std::string::npos) << st.message();
}

TEST(EnvOps, WrongActionShapeAtRunTimeIsAnError) {
  OperatorHarness h("env.step", json::object(), &ops_registry());
  h.resource("env", "env.simple_spread", env_params())
      .input("actions", i32_tensor({kE, kN + 1}, 0));
  Status st = h.build();
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.message().find("'actions' has shape [7, 4], expected [7, 3]"), std::string::npos)
      << st.message();
}

TEST(EnvOps, DiscreteEnvRefusesContinuousActions) {
  OperatorHarness h("env.step", json::object(), &ops_registry());
  h.resource("env", "env.simple_spread", env_params())
      .input("actions_continuous", Tensor(DType::kF32, Shape{kE, kN, 5}));
  Status st = h.build();
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.message().find("discrete: connect 'actions'"), std::string::npos) << st.message();
}

TEST(EnvOps, SteppingAfterTruncationWithoutResetIsAnError) {
  OperatorHarness h("env.step", json::object(), &ops_registry());
  h.resource("env", "env.simple_spread", env_params(kE, 2))
      .input("actions", i32_tensor({kE, kN}, 0));
  ASSERT_TRUE(h.build().ok());
  env_of(h)->env().reset(1, 0);
  ASSERT_TRUE(h.run(2).ok());
  for (int e = 0; e < kE; ++e) {
    EXPECT_EQ(h.output("truncated").i32()[e], 1);
    EXPECT_EQ(h.output("done").i32()[e], 1);
  }
  Status st = h.run(1);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.message().find("truncated"), std::string::npos) << st.message();
  EXPECT_NE(st.message().find("env 0"), std::string::npos) << st.message();
}

// A wrong action shape is caught by validation, with the JSON pointer of the input.
TEST(EnvOps, ValidationReportsWrongActionShapeWithPointer) {
  json p = {
      {"pipeline", "shape"},
      {"resources",
       {{"env", {{"type", "env.simple_spread"}, {"params", env_params()}}},
        {"env4", {{"type", "env.simple_spread"}, {"params", {{"agents", 4}, {"envs", kE}}}}}}},
      {"graphs",
       {{"step",
         {{{"id", "act"}, {"op", "policy.random"}, {"uses", {{"env", "env4"}}}},
          {{"id", "step"}, {"op", "env.step"}, {"in", {{"actions", "act.actions"}}}}}}}}};
  LoadResult r = load_pipeline_json(p, ops_registry());
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(testing::HasDiagnostic(r.diagnostics, "/graphs/step/1/in/actions", "shape mismatch"));
}

TEST(EnvOps, ValidationReportsObserveStepRace) {
  // observe reads env and step writes it with no path between them: a race.
  json p = {{"pipeline", "race"},
            {"resources", {{"env", {{"type", "env.simple_spread"}, {"params", env_params()}}}}},
            {"graphs",
             {{"step",
               {{{"id", "observe"}, {"op", "env.observe"}},
                {{"id", "act"}, {"op", "policy.random"}},
                {{"id", "step"}, {"op", "env.step"}, {"in", {{"actions", "act.actions"}}}}}}}}};
  LoadResult r = load_pipeline_json(p, ops_registry());
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(testing::HasDiagnostic(r.diagnostics, "/graphs/step/2/uses/env", "resource race"));
}

TEST(EnvOps, ValidationRejectsOutOfRangeEnvParam) {
  json p = {{"pipeline", "range"},
            {"resources", {{"env", {{"type", "env.simple_spread"}, {"params", {{"agents", 0}}}}}}},
            {"graphs", {{"g", {{{"id", "reset"}, {"op", "env.reset"}}}}}}};
  LoadResult r = load_pipeline_json(p, ops_registry());
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(testing::HasDiagnostic(r.diagnostics, "/resources/env/params/agents", ""));
}

TEST(EnvOps, StateDictRoundTripsExactly) {
  OperatorHarness h("env.reset", json::object(), &ops_registry());
  h.resource("env", "env.simple_spread", env_params());
  ASSERT_TRUE(h.run(1).ok());
  SimpleSpreadResource* r = env_of(h);
  StateDict d;
  ASSERT_TRUE(r->save_state(d).ok());
  const double x = r->env().agent_x()[4];
  r->env().reset(777, 3);
  ASSERT_NE(r->env().agent_x()[4], x);
  ASSERT_TRUE(r->load_state(d).ok());
  EXPECT_EQ(r->env().agent_x()[4], x);
}

// ---------------------------------------------------------------------------------------------

TEST(PolicyOps, RandomMatchesLibraryStream) {
  OperatorHarness h("policy.random", json::object(), &ops_registry());
  h.resource("env", "env.simple_spread", env_params()).seed(42).block_rows(2).threads(2);
  ASSERT_TRUE(h.run(3).ok());  // steps 0, 1, 2 of episode 0
  std::vector<int32_t> ref(static_cast<size_t>(kE * kN));
  policy::RandomPolicy(42, kN).act_rows(0, 2, 0, kE, ref.data());
  const Tensor& a = h.output("actions");
  ASSERT_EQ(a.shape(), (Shape{kE, kN}));
  for (size_t i = 0; i < ref.size(); ++i) EXPECT_EQ(a.i32()[i], ref[i]);
}

TEST(PolicyOps, OracleAssignsAtEpisodeStartAndMatchesLibrary) {
  OperatorHarness h("policy.oracle", json::object(), &ops_registry());
  h.resource("env", "env.simple_spread", env_params()).block_rows(3);
  ASSERT_TRUE(h.build().ok());
  env_of(h)->env().reset(9, 0);
  ASSERT_TRUE(h.run(1).ok());
  policy::AssignmentOracle ref(kE, kN);
  ref.assign_rows(env_of(h)->env(), 0, kE);
  std::vector<int32_t> a(static_cast<size_t>(kE * kN));
  ref.act_rows(env_of(h)->env(), 0, kE, a.data());
  for (size_t i = 0; i < a.size(); ++i) EXPECT_EQ(h.output("actions").i32()[i], a[i]);
}

TEST(PolicyOps, OracleRefusesContinuousEnv) {
  json p = env_params();
  p["continuous"] = true;
  OperatorHarness h("policy.oracle", json::object(), &ops_registry());
  h.resource("env", "env.simple_spread", p);
  Status st = h.build();
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.message().find("discrete"), std::string::npos);
}

// ---------------------------------------------------------------------------------------------

json final_curriculum() {
  return {{"local_ratio", {1.0, 0.5}}, {"coverage_threshold", {0.5, 0.15}}, {"mode", "final"}};
}

TEST(CurriculumOps, ShapeRewardMatchesLibraryAtCurriculumTau) {
  Tensor reward(DType::kF32, Shape{kE, kN}), nearest(DType::kF32, Shape{kE, kN});
  for (int q = 0; q < kE * kN; ++q) {
    reward.f32()[q] = -0.1f * static_cast<float>(q);
    nearest.f32()[q] = 0.02f * static_cast<float>(q % 11);
  }
  OperatorHarness h("curriculum.shape_reward", {{"proximity_weight", 4.0}}, &ops_registry());
  h.resource("curriculum", "curriculum.schedule", final_curriculum())
      .input("reward", reward)
      .input("nearest", nearest)
      .block_rows(2);
  ASSERT_TRUE(h.run(1).ok());
  std::vector<double> r(static_cast<size_t>(kE * kN)), d(r.size()), s(r.size());
  for (size_t q = 0; q < r.size(); ++q) {
    r[q] = reward.f32()[q];
    d[q] = nearest.f32()[q];
  }
  curriculum::ShapingParams sp;
  sp.proximity_weight = 4.0;
  curriculum::shape_rewards_rows(kN, 0, kE, d.data(), r.data(), 0.15, sp, s.data());
  for (size_t q = 0; q < s.size(); ++q)
    EXPECT_EQ(h.output("shaped").f32()[q], static_cast<float>(s[q])) << q;
}

TEST(CurriculumOps, DecayPushesLocalRatioOfTheEpisodeIntoTheEnv) {
  json p = {
      {"pipeline", "decay"},
      {"resources",
       {{"env", {{"type", "env.simple_spread"}, {"params", env_params()}}},
        {"curriculum",
         {{"type", "curriculum.schedule"},
          {"params",
           {{"episodes", 10}, {"local_ratio", {1.0, 0.5}}, {"coverage_threshold", {0.5, 0.1}}}}}}}},
      {"graphs",
       {{"curriculum", {{{"id", "decay"}, {"op", "curriculum.decay"}}}},
        {"values", {{{"id", "values"}, {"op", "curriculum.values"}}}}}}};
  LoadResult r = load_pipeline_json(p, ops_registry());
  ASSERT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
  auto rt = Runtime::create(r.pipeline);
  ASSERT_TRUE(rt.ok()) << rt.status().message();
  auto* env = dynamic_cast<SimpleSpreadResource*>(rt.value()->resource("env"));
  for (int64_t ep : {0, 4, 10, 20}) {
    ASSERT_TRUE(rt.value()->run_graph("curriculum", ep, 0).ok());
    ASSERT_TRUE(rt.value()->run_graph("values", ep, 0).ok());
    const double lr = 1.0 + (0.5 - 1.0) * std::min(1.0, static_cast<double>(ep) / 10.0);
    const double tau = 0.5 + (0.1 - 0.5) * std::min(1.0, static_cast<double>(ep) / 10.0);
    EXPECT_DOUBLE_EQ(env->env().local_ratio(), lr) << ep;
    EXPECT_DOUBLE_EQ(rt.value()->output("curriculum", "decay", "local_ratio")->scalar, lr);
    const MetricRecord& m = rt.value()->output("values", "values", "values")->metrics;
    EXPECT_DOUBLE_EQ(m.get(m.index_of("coverage_threshold")), tau) << ep;
  }
}

TEST(CurriculumOps, BadCurriculumIsRefusedWithItsField) {
  json p = {{"pipeline", "bad"},
            {"resources",
             {{"curriculum",
               {{"type", "curriculum.schedule"},
                {"params",
                 {{"kind", "constant"},
                  {"local_ratio", {1.0, 0.5}},
                  {"coverage_threshold", {0.2, 0.2}}}}}}}},
            {"graphs", {{"values", {{{"id", "values"}, {"op", "curriculum.values"}}}}}}};
  LoadResult r = load_pipeline_json(p, ops_registry());
  ASSERT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
  auto rt = Runtime::create(r.pipeline);
  ASSERT_FALSE(rt.ok());
  EXPECT_NE(rt.status().message().find("local_ratio"), std::string::npos) << rt.status().message();
}

// ---------------------------------------------------------------------------------------------

TEST(MetricsOps, AccumulateLogsFinishedEpisodesLikeTheLibrary) {
  constexpr int kT = 4;
  env::SimpleSpread sim({kN, kE, kT, 0.5, false});
  sim.reset(2, 0);
  Tensor g(DType::kF32, Shape{kE}), l(DType::kF32, Shape{kE, kN}), d(DType::kF32, Shape{kE, kN});
  Tensor cp(DType::kI32, Shape{kE}), tr(DType::kI32, Shape{kE});
  auto fill = [&] {
    for (int e = 0; e < kE; ++e) {
      g.f32()[e] = static_cast<float>(sim.global_reward()[e]);
      cp.i32()[e] = sim.colliding_pairs()[e];
      tr.i32()[e] = sim.truncated()[e];
    }
    for (int q = 0; q < kE * kN; ++q) {
      l.f32()[q] = static_cast<float>(sim.local_reward()[q]);
      d.f32()[q] = static_cast<float>(sim.landmark_nearest_distance()[q]);
    }
  };
  metrics::EpisodeAccumulator ref(kE, kN);
  std::vector<double> gd(kE), ld(kE * kN), dd(kE * kN);
  OperatorHarness h("metrics.accumulate", json::object(), &ops_registry());
  h.resource("log", "metrics.episode_log").block_rows(3).threads(2);
  for (int t = 0; t < kT; ++t) {
    sim.step(random_actions(kE, 0, static_cast<uint64_t>(t)).i32());
    fill();
    for (int e = 0; e < kE; ++e) gd[e] = g.f32()[e];
    for (int q = 0; q < kE * kN; ++q) {
      ld[q] = l.f32()[q];
      dd[q] = d.f32()[q];
    }
    ref.add_step({gd.data(), ld.data(), sim.colliding_pairs(), dd.data(), nullptr});
    if (t == 0) {
      h.input("global_reward", g).input("local_reward", l).input("colliding_pairs", cp);
      h.input("nearest", d).input("truncated", tr);
      ASSERT_TRUE(h.build().ok());
    } else {
      h.set_input("global_reward", g);
      h.set_input("local_reward", l);
      h.set_input("colliding_pairs", cp);
      h.set_input("nearest", d);
      h.set_input("truncated", tr);
    }
    ASSERT_TRUE(h.run(1).ok());
  }
  auto* log = dynamic_cast<EpisodeLogResource*>(h.runtime().resource("log"));
  ASSERT_NE(log, nullptr);
  ASSERT_EQ(log->num_rows(), kE);
  const EpisodeReporter& rep = *log;
  EXPECT_EQ(rep.num_key_columns(), 2);
  EXPECT_EQ(rep.columns()[0], "episode");
  EXPECT_EQ(rep.columns()[1], "env");
  const int steps = log->column_index("env_steps");
  for (int e = 0; e < kE; ++e) {
    const double* row = rep.row(e);
    EXPECT_EQ(row[1], e);
    const metrics::EpisodeMetrics m = ref.result(e);
    for (metrics::Metric k : metrics::all_metrics())
      EXPECT_EQ(row[log->column_index(std::string(metrics::metric_name(k)))],
                metrics::metric_value(m, k))
          << metrics::metric_name(k);
    EXPECT_EQ(row[steps], kT);
  }
  const std::string table = format_reporter_summary(rep, "test");
  EXPECT_NE(table.find("landmarks_covered_tau"), std::string::npos) << table;
  EXPECT_NE(table.find("n = 7"), std::string::npos) << table;
  EXPECT_NE(table.find("env_steps | 4.000 ± 0.000"), std::string::npos) << table;
}

}  // namespace
}  // namespace mf
