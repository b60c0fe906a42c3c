// Overrides that address nodes by id, and the "evaluation" section as the graph parses it: its
// keys (every problem with a pointer under /evaluation) and canonical form. The derived
// evaluation pipeline is the training tools' (tests/tools/evaluation_pipeline_test.cc).
#include <gtest/gtest.h>

#include <fstream>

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

// A two-resource pipeline of core ops (data/evaluation_base.json) with this evaluation section.
json with_evaluation(const json& section) {
  std::ifstream f(kData + "evaluation_base.json");
  json j = json::parse(f);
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

TEST(EvaluationSection, NullOverrideIsDropped) {
  auto r = load_pipeline_json(with_evaluation({{"set", {{"graphs.gone.x.params.value", nullptr}}}}),
                              testing::test_registry());
  ASSERT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
  EXPECT_TRUE(r.pipeline->evaluation.sets.empty());
}

// Without the training tools' pass the graph does not derive the evaluation pipeline: an
// override of an unknown node passes the format (train::check_evaluation reports it).
TEST(EvaluationSection, TheGraphAloneDoesNotDeriveTheEvaluationPipeline) {
  auto r = load_pipeline_json(with_evaluation({{"set", {{"graphs.main.act.params.greedy", true}}}}),
                              testing::test_registry());
  EXPECT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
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
        BadSection{"ScheduleWithEpisodes",
                   {{"schedule", {{"episodes", 3}, {"episode", {"main"}}}}},
                   "/evaluation/schedule/episodes",
                   "unknown key"},
        BadSection{"LogUnknownResource", {{"log", "log"}}, "/evaluation/log", "unknown resource"}),
    [](const ::testing::TestParamInfo<BadSection>& i) { return std::string(i.param.name); });

}  // namespace
}  // namespace mf
