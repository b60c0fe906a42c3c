// Overrides that address nodes by id, and the "evaluation" section: its validation (every
// problem with a pointer under /evaluation) and the derived evaluation pipeline.
#include <gtest/gtest.h>

#include "graph/pipeline.h"
#include "graph/testing/harness.h"
#include "graph/testing/matchers.h"

namespace mf {
namespace {

using nlohmann::json;
using testing::HasDiagnostic;

const std::string kData = MF_SOURCE_DIR "/tests/graph/data/";

TEST(Override, PartOnAnArrayOfNodesSelectsTheNodeById) {
  LoadOptions opt;
  opt.sets = {{"graphs.main.src.params.value", "3.5"}, {"graphs.main.1.doc", "by index"}};
  auto r = load_pipeline_file(kData + "base.json", testing::test_registry(), opt);
  ASSERT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
  const GraphSpec& g = r.pipeline->graphs[0];
  EXPECT_EQ(g.nodes[0].id, "src");
  EXPECT_EQ(g.nodes[0].params["value"], 3.5);
  EXPECT_EQ(r.pipeline->canonical["graphs"]["main"][1]["doc"], "by index");
}

TEST(Override, UnknownNodeIdListsTheIdsPresent) {
  LoadOptions opt;
  opt.sets = {{"graphs.main.scr.params.value", "1"}};
  auto r = load_pipeline_file(kData + "base.json", testing::test_registry(), opt);
  ASSERT_EQ(r.diagnostics.size(), 1u);
  EXPECT_EQ(r.diagnostics[0].file, "<--set>");
  EXPECT_NE(r.diagnostics[0].message.find("no element with id 'scr' (ids: src, store)"),
            std::string::npos)
      << r.diagnostics[0].message;
}

TEST(Override, NonIndexOnAnArrayWithoutIdsIsRejected) {
  json j = {{"a", {1, 2}}};
  EXPECT_EQ(apply_override(j, Override{"a.x", "1"}), "'x' is not an array index");
  EXPECT_EQ(apply_override(j, Override{"a.1", "5"}), "");
  EXPECT_EQ(j["a"][1], 5);
}

// A two-resource pipeline of core ops whose evaluation section carries the accumulator.
json with_evaluation(const json& section) {
  json j = {{"pipeline", "evalbase"},
            {"seed", 3},
            {"meta", {{"envs", 2}}},
            {"resources", {{"acc", {{"type", "core.accumulator"}, {"params", {{"rows", 4}}}}}}},
            {"graphs",
             {{"main",
               {{{"id", "src"}, {"op", "core.constant"}, {"params", {{"rows", 4}, {"value", 1.0}}}},
                {{"id", "store"}, {"op", "core.accumulate"}, {"in", {{"x", "src.out"}}}}}},
              {"other", {{{"id", "c"}, {"op", "core.constant"}}}}}},
            {"schedule",
             {{"episodes", 7},
              {"episode", {"main", "other"}},
              {"every", {{{"episodes", 2}, {"run", {"other"}}}}}}}};
  j["evaluation"] = section;
  return j;
}

TEST(EvaluationSection, ValidSectionIsCanonicalWithDefaults) {
  auto r = load_pipeline_json(
      with_evaluation({{"carry", {"acc"}}, {"set", {{"graphs.main.src.params.value", 2.0}}}}),
      testing::test_registry());
  ASSERT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
  const EvaluationSpec& ev = r.pipeline->evaluation;
  EXPECT_TRUE(ev.present);
  EXPECT_EQ(ev.episodes, 100);
  EXPECT_EQ(ev.max_envs, 100);
  ASSERT_EQ(ev.carry.size(), 1u);
  EXPECT_EQ(ev.carry[0], "acc");
  const json& c = r.pipeline->canonical["evaluation"];
  EXPECT_EQ(c["episodes"], 100);
  EXPECT_EQ(c["set"]["graphs.main.src.params.value"], 2.0);
  // The canonical form (evaluation included) validates to the same pipeline.
  auto again = load_pipeline_json(r.pipeline->canonical, testing::test_registry());
  ASSERT_TRUE(again.ok()) << format_diagnostics(again.diagnostics);
  EXPECT_EQ(again.pipeline->canonical, r.pipeline->canonical);
}

TEST(EvaluationSection, DerivedPipelineIsTheCanonicalFormWithTheOverrides) {
  auto r = load_pipeline_json(with_evaluation({{"episodes", 5},
                                               {"max_envs", 2},
                                               {"envs", "meta.envs"},
                                               {"set", {{"graphs.main.src.params.value", 2.0}}},
                                               {"schedule", {{"episode", {"main"}}}}}),
                              testing::test_registry());
  ASSERT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
  EvaluationLayout lay;
  auto e = load_evaluation_pipeline(*r.pipeline, testing::test_registry(), 0, 12345, {}, &lay);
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
  auto r2 = load_pipeline_json(with_evaluation({{"envs", "meta.envs"}}), testing::test_registry());
  ASSERT_TRUE(r2.ok()) << format_diagnostics(r2.diagnostics);
  auto e2 = load_evaluation_pipeline(*r2.pipeline, testing::test_registry(), 1, 1, {}, &lay);
  ASSERT_TRUE(e2.ok()) << format_diagnostics(e2.diagnostics);
  EXPECT_EQ(lay.envs, 1);
  EXPECT_EQ(lay.schedule_episodes, 1);
  EXPECT_EQ(e2.pipeline->schedule.episode.size(), 2u);
  EXPECT_TRUE(e2.pipeline->schedule.every.empty());
}

TEST(EvaluationSection, NullOverrideIsDropped) {
  auto r = load_pipeline_json(with_evaluation({{"set", {{"graphs.gone.x.params.value", nullptr}}}}),
                              testing::test_registry());
  ASSERT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
  EXPECT_TRUE(r.pipeline->evaluation.sets.empty());
}

TEST(EvaluationSection, PipelineWithoutSectionHasNoEvaluationPipeline) {
  auto r = load_pipeline_file(kData + "base.json", testing::test_registry());
  ASSERT_TRUE(r.ok());
  auto e = load_evaluation_pipeline(*r.pipeline, testing::test_registry(), 0, 1);
  EXPECT_FALSE(e.ok());
  ASSERT_EQ(e.diagnostics.size(), 1u);
  EXPECT_NE(e.diagnostics[0].message.find("no \"evaluation\" section"), std::string::npos);
}

struct BadSection {
  const char* name;
  json section;
  const char* pointer;
  const char* message;
};

class EvaluationSectionErrors : public ::testing::TestWithParam<BadSection> {};

TEST_P(EvaluationSectionErrors, ReportedWithAPointerIntoTheSection) {
  const BadSection& b = GetParam();
  auto r = load_pipeline_json(with_evaluation(b.section), testing::test_registry());
  EXPECT_FALSE(r.ok());
  EXPECT_TRUE(HasDiagnostic(r.diagnostics, b.pointer, b.message));
}

INSTANTIATE_TEST_SUITE_P(
    All, EvaluationSectionErrors,
    ::testing::Values(
        BadSection{"NotAnObject", json(3), "/evaluation", "must be an object"},
        BadSection{"UnknownKey", {{"episode", 3}}, "/evaluation/episode", "unknown key"},
        BadSection{"ZeroEpisodes", {{"episodes", 0}}, "/evaluation/episodes", "bad value"},
        BadSection{"CarryUnknownResource",
                   {{"carry", {"acc", "actor"}}},
                   "/evaluation/carry/1",
                   "unknown resource 'actor'"},
        BadSection{"CarryTwice", {{"carry", {"acc", "acc"}}}, "/evaluation/carry/1", "twice"},
        BadSection{"CarryNotArray", {{"carry", "acc"}}, "/evaluation/carry", "array"},
        BadSection{"SetUnknownNode",
                   {{"set", {{"graphs.main.act.params.greedy", true}}}},
                   "/evaluation/set/graphs.main.act.params.greedy",
                   "no element with id 'act' (ids: src, store)"},
        BadSection{"SetUnknownParameter",
                   {{"set", {{"graphs.main.src.params.greedy", true}}}},
                   "/evaluation/set/graphs.main.src.params.greedy",
                   "unknown parameter 'greedy'"},
        BadSection{"SetOutOfRange",
                   {{"set", {{"resources.acc.params.rows", 0}}}},
                   "/evaluation/set/resources.acc.params.rows",
                   "value out of range"},
        BadSection{"EnvsNotAnInteger",
                   {{"envs", "resources.acc.type"}},
                   "/evaluation/envs",
                   "does not name the env count"},
        BadSection{"EnvsMissing", {{"envs", "meta.nothing"}}, "/evaluation/envs", "env count"},
        BadSection{"ScheduleUnknownGraph",
                   {{"schedule", {{"episode", {"main", "update"}}}}},
                   "/evaluation/schedule/episode/1",
                   "unknown graph 'update'"},
        BadSection{"ScheduleWithEpisodes",
                   {{"schedule", {{"episodes", 3}, {"episode", {"main"}}}}},
                   "/evaluation/schedule/episodes",
                   "unknown key"},
        BadSection{"LogUnknownResource", {{"log", "log"}}, "/evaluation/log", "unknown resource"}),
    [](const ::testing::TestParamInfo<BadSection>& i) { return std::string(i.param.name); });

}  // namespace
}  // namespace mf
