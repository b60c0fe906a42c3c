// The evaluation protocol's pipeline (tools/train/evaluation_pipeline.h): the derivation from a
// pipeline's "evaluation" section, and check_evaluation, the validation pass that reports the
// derived pipeline's problems under /evaluation when added to LoadOptions::passes (as every
// marlflow command does).
#include "tools/train/evaluation_pipeline.h"

#include <gtest/gtest.h>

#include <fstream>
#include <string>

#include "graph/testing/harness.h"
#include "graph/testing/matchers.h"

namespace mf::train {
namespace {

using nlohmann::json;
using testing::HasDiagnostic;

const std::string kData = MF_SOURCE_DIR "/tests/graph/data/";

// A two-resource pipeline of core ops (tests/graph/data/evaluation_base.json) with this section.
json with_evaluation(const json& section) {
  std::ifstream f(kData + "evaluation_base.json");
  json j = json::parse(f);
  j["evaluation"] = section;
  return j;
}

LoadOptions with_check() {
  LoadOptions o;
  o.passes = {check_evaluation};
  return o;
}

TEST(EvaluationPipeline, DerivedPipelineIsTheCanonicalFormWithTheOverrides) {
  auto r = load_pipeline_json(with_evaluation({{"episodes", 5},
                                               {"max_envs", 2},
                                               {"envs", "meta.envs"},
                                               {"set", {{"graphs.main.src.params.value", 2.0}}},
                                               {"schedule", {{"episode", {"main"}}}}}),
                              mf::testing::test_registry(), with_check());
  ASSERT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
  EvaluationLayout lay;
  auto e = load_evaluation_pipeline(*r.pipeline, mf::testing::test_registry(), 0, 12345, {}, &lay);
  ASSERT_TRUE(e.ok()) << format_diagnostics(e.diagnostics);
  const Pipeline& q = *e.pipeline;
  EXPECT_EQ(q.name, "evalbase-evaluation");
  EXPECT_EQ(q.seed, 12345u);
  EXPECT_EQ(q.graphs[static_cast<size_t>(q.graph_index("main"))].nodes[0].params["value"], 2.0);
  EXPECT_EQ(q.canonical["meta"]["envs"], 2);
  EXPECT_FALSE(q.evaluation.present);
  EXPECT_EQ(lay.episodes, 5);
  EXPECT_EQ(lay.envs, 2);
  EXPECT_EQ(lay.schedule_episodes, 3);  // ceil(5 / 2)
  EXPECT_EQ(q.schedule.episodes, 3);
  ASSERT_EQ(q.schedule.episode.size(), 1u);  // the section's episode list
  EXPECT_TRUE(q.schedule.every.empty());
  // An explicit episode count; without a schedule the pipeline's episode list is kept.
  auto r2 = load_pipeline_json(with_evaluation({{"envs", "meta.envs"}}),
                               mf::testing::test_registry(), with_check());
  ASSERT_TRUE(r2.ok()) << format_diagnostics(r2.diagnostics);
  auto e2 = load_evaluation_pipeline(*r2.pipeline, mf::testing::test_registry(), 1, 1, {}, &lay);
  ASSERT_TRUE(e2.ok()) << format_diagnostics(e2.diagnostics);
  EXPECT_EQ(lay.envs, 1);
  EXPECT_EQ(lay.schedule_episodes, 1);
  EXPECT_EQ(e2.pipeline->schedule.episode.size(), 2u);
  EXPECT_TRUE(e2.pipeline->schedule.every.empty());
}

TEST(EvaluationPipeline, PipelineWithoutSectionHasNoEvaluationPipeline) {
  auto r = load_pipeline_file(kData + "base.json", mf::testing::test_registry(), with_check());
  ASSERT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);  // the check passes it
  auto e = load_evaluation_pipeline(*r.pipeline, mf::testing::test_registry(), 0, 1);
  EXPECT_FALSE(e.ok());
  ASSERT_EQ(e.diagnostics.size(), 1u);
  EXPECT_NE(e.diagnostics[0].message.find("no \"evaluation\" section"), std::string::npos);
}

TEST(EvaluationPipeline, CarriedResourceOfAnotherTypeIsReportedAtItsCarryEntry) {
  json j = with_evaluation(
      {{"carry", {"acc", "spare"}}, {"set", {{"resources.spare.type", "core.accumulator"}}}});
  j["resources"]["spare"] = {{"type", "testing.rendezvous"}};
  auto r = load_pipeline_json(j, mf::testing::test_registry(), with_check());
  EXPECT_FALSE(r.ok());
  EXPECT_TRUE(HasDiagnostic(r.diagnostics, "/evaluation/carry/1",
                            "carried resource 'spare' has another type in the evaluation pipeline"))
      << format_diagnostics(r.diagnostics);
}

struct BadDerivation {
  const char* name;
  json section;
  const char* pointer;
  const char* message;
};

class EvaluationPipelineErrors : public ::testing::TestWithParam<BadDerivation> {};

TEST_P(EvaluationPipelineErrors, ReportedWithAPointerIntoTheSection) {
  const BadDerivation& b = GetParam();
  auto r =
      load_pipeline_json(with_evaluation(b.section), mf::testing::test_registry(), with_check());
  EXPECT_FALSE(r.ok());
  EXPECT_TRUE(HasDiagnostic(r.diagnostics, b.pointer, b.message))
      << format_diagnostics(r.diagnostics);
}

INSTANTIATE_TEST_SUITE_P(
    All, EvaluationPipelineErrors,
    ::testing::Values(
        BadDerivation{"SetUnknownNode",
                      {{"set", {{"graphs.main.act.params.greedy", true}}}},
                      "/evaluation/set/graphs.main.act.params.greedy",
                      "no element with id 'act' (ids: src, store)"},
        BadDerivation{"SetUnknownParameter",
                      {{"set", {{"graphs.main.src.params.greedy", true}}}},
                      "/evaluation/set/graphs.main.src.params.greedy",
                      "unknown parameter 'greedy'"},
        BadDerivation{"SetOutOfRange",
                      {{"set", {{"resources.acc.params.rows", 0}}}},
                      "/evaluation/set/resources.acc.params.rows",
                      "value out of range"},
        BadDerivation{"EnvsNotAnInteger",
                      {{"envs", "resources.acc.type"}},
                      "/evaluation/envs",
                      "does not name the env count"},
        BadDerivation{"EnvsMissing", {{"envs", "meta.nothing"}}, "/evaluation/envs", "env count"},
        BadDerivation{"ScheduleUnknownGraph",
                      {{"schedule", {{"episode", {"main", "update"}}}}},
                      "/evaluation/schedule/episode/1",
                      "unknown graph 'update'"}),
    [](const ::testing::TestParamInfo<BadDerivation>& i) { return std::string(i.param.name); });

}  // namespace
}  // namespace mf::train
