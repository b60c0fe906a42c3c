// Loading: extends, --set/--seed/--threads overrides, canonical output.
#include <gtest/gtest.h>

#include "graph/pipeline.h"
#include "graph/testing/harness.h"
#include "graph/testing/matchers.h"

namespace mf {
namespace {

using nlohmann::json;
using testing::HasDiagnostic;

const std::string kData = MF_SOURCE_DIR "/tests/graph/data/";

TEST(PipelineLoad, ExtendsMergesObjectsAndNodeListsById) {
  auto r = load_pipeline_file(kData + "child.json", testing::test_registry());
  ASSERT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
  const Pipeline& p = *r.pipeline;
  EXPECT_EQ(p.name, "child");
  EXPECT_EQ(p.seed, 1u);                     // from the base
  EXPECT_EQ(p.schedule.episodes, 5);         // overridden
  ASSERT_EQ(p.schedule.episode.size(), 1u);  // kept from the base (object merge)
  EXPECT_EQ(p.schedule.episode[0].repeat, 3);
  ASSERT_EQ(p.graphs.size(), 1u);
  ASSERT_EQ(p.graphs[0].nodes.size(), 3u);  // merged by id: src overridden, total added
  EXPECT_EQ(p.graphs[0].nodes[0].params["value"], 2.0);
  EXPECT_EQ(p.graphs[0].nodes[0].params["rows"], 10);  // the rest of src from the base
  EXPECT_EQ(p.graphs[0].nodes[1].id, "store");
  EXPECT_EQ(p.graphs[0].nodes[2].id, "total");
}

TEST(PipelineLoad, SetOverridesNestedValuesBeforeValidation) {
  LoadOptions opt;
  opt.sets = {{"resources.acc.params.width", "3"},
              {"graphs.main.0.params.width", "3"},
              {"pipeline", "renamed"}};
  auto r = load_pipeline_file(kData + "base.json", testing::test_registry(), opt);
  ASSERT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
  EXPECT_EQ(r.pipeline->resources[0].params["width"], 3);
  EXPECT_EQ(r.pipeline->name, "renamed");  // not JSON: taken as a string
}

TEST(PipelineLoad, BadOverrideIsReportedLikeABadFile) {
  LoadOptions opt;
  opt.sets = {{"resources.acc.params.width", "0"}};
  auto r = load_pipeline_file(kData + "base.json", testing::test_registry(), opt);
  EXPECT_TRUE(HasDiagnostic(r.diagnostics, "/resources/acc/params/width", "value out of range"));
  // The accumulator width now disagrees with the constant's width.
  EXPECT_FALSE(r.ok());
}

TEST(PipelineLoad, UnapplicableOverrideNamesThePath) {
  LoadOptions opt;
  opt.sets = {{"seed.x", "1"}};
  auto r = load_pipeline_file(kData + "base.json", testing::test_registry(), opt);
  ASSERT_EQ(r.diagnostics.size(), 1u);
  EXPECT_EQ(r.diagnostics[0].file, "<--set>");
  EXPECT_EQ(r.diagnostics[0].pointer, "/seed/x");
}

TEST(PipelineLoad, SeedAndThreadsOverride) {
  LoadOptions opt;
  opt.seed = 99;
  opt.threads = 1;
  auto r = load_pipeline_file(kData + "base.json", testing::test_registry(), opt);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r.pipeline->seed, 99u);
  EXPECT_EQ(r.pipeline->threads, 1);
}

TEST(PipelineLoad, CanonicalFillsEveryDefault) {
  json j = {{"graphs", {{"main", {{{"id", "c"}, {"op", "core.noise"}}}}}}};
  auto r = load_pipeline_json(j, testing::test_registry());
  ASSERT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
  const json& c = r.pipeline->canonical;
  EXPECT_EQ(c["seed"], 0);
  EXPECT_EQ(c["threads"], kDefaultThreads);
  EXPECT_EQ(c["block_rows"], kDefaultBlockRows);
  EXPECT_EQ(c["schema"], kSchemaVersion);
  const json& params = c["graphs"]["main"][0]["params"];
  EXPECT_EQ(params["rows"], 1);
  EXPECT_EQ(params["width"], 1);
  EXPECT_EQ(params["stream"], "core.noise");
  EXPECT_EQ(params["scale"], 1.0);
  EXPECT_EQ(c["schedule"]["episodes"], 1);
  EXPECT_EQ(c["schedule"]["episode"][0]["graph"], "main");
  // The canonical form validates to the same pipeline.
  auto again = load_pipeline_json(c, testing::test_registry());
  ASSERT_TRUE(again.ok()) << format_diagnostics(again.diagnostics);
  EXPECT_EQ(again.pipeline->canonical, c);
}

TEST(PipelineLoad, DefaultResourceBindingUsesTheSlotName) {
  auto r = load_pipeline_file(kData + "base.json", testing::test_registry());
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r.pipeline->canonical["graphs"]["main"][1]["uses"]["acc"], "acc");
}

TEST(PipelineLoad, RepeatReferenceResolvesAgainstResolvedResourceParams) {
  json j = {
      {"resources", {{"acc", {{"type", "core.accumulator"}}}}},
      {"graphs", {{"main", {{{"id", "c"}, {"op", "core.constant"}}}}}},
      {"schedule", {{"episode", {{{"graph", "main"}, {"repeat", "resources.acc.params.rows"}}}}}}};
  auto r = load_pipeline_json(j, testing::test_registry());
  ASSERT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
  EXPECT_EQ(r.pipeline->schedule.episode[0].repeat, 1);  // the default rows
}

// LoadOptions::passes: the caller's checks run in order on the complete pipeline once the
// built-in passes are clean, and their problems fail the load.
TEST(PipelineLoad, CallerPassesRunOnACleanPipelineAndTheirProblemsFailTheLoad) {
  std::vector<std::string> seen;
  LoadOptions opt;
  opt.passes = {[&](const Pipeline& p, Registry&, const LoadOptions& o, Diagnostics& out) {
                  seen.push_back("first " + p.name + " " + std::to_string(o.passes.size()));
                  EXPECT_EQ(p.canonical["pipeline"], "base");
                },
                [&](const Pipeline& p, Registry&, const LoadOptions&, Diagnostics& out) {
                  seen.push_back("second");
                  Diagnostic d;
                  d.file = p.file;
                  d.pointer = "/graphs/main";
                  d.message = "the caller's check";
                  out.push_back(d);
                }};
  auto r = load_pipeline_file(kData + "base.json", testing::test_registry(), opt);
  EXPECT_FALSE(r.ok());
  EXPECT_EQ(r.pipeline, nullptr);
  EXPECT_TRUE(HasDiagnostic(r.diagnostics, "/graphs/main", "the caller's check"));
  EXPECT_EQ(seen, (std::vector<std::string>{"first base 2", "second"}));
  // Not on a pipeline the built-in passes refused.
  seen.clear();
  opt.sets = {{"graphs.main.src.params.rows", "0"}};
  r = load_pipeline_file(kData + "base.json", testing::test_registry(), opt);
  EXPECT_FALSE(r.ok());
  EXPECT_TRUE(seen.empty());
  EXPECT_FALSE(HasDiagnostic(r.diagnostics, "/graphs/main", "the caller's check"));
}

TEST(PipelineLoad, DemoPipelineValidates) {
  auto r = load_pipeline_file(MF_SOURCE_DIR "/pipelines/demo.json", testing::test_registry());
  EXPECT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
}

TEST(PipelineLoad, SchemaDescribesTopLevelKeys) {
  json s = pipeline_json_schema();
  for (const char* k :
       {"graphs", "resources", "schedule", "plugins", "seed", "threads", "block_rows", "extends"})
    EXPECT_TRUE(s["properties"].contains(k)) << k;
}

}  // namespace
}  // namespace mf
