// Loading: extends, --set/--seed/--threads overrides, canonical output.
#include <gtest/gtest.h>

#include "base/json_read.h"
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

// Issue 13 row 1: a number outside the range of a double used to escape the parser as an
// exception and abort; it is a diagnostic naming the file and the value's pointer.
TEST(PipelineLoad, NumberOutOfDoubleRangeNamesFileAndPointer) {
  Diagnostics ds;
  EXPECT_FALSE(parse_json_text(R"({"pipeline": "p", "seed": 1e309})", "p.json", ds));
  ASSERT_EQ(ds.size(), 1u);
  EXPECT_EQ(ds[0].file, "p.json");
  EXPECT_TRUE(HasDiagnostic(ds, "/seed", "number overflow parsing '1e309'"));
  EXPECT_NE(ds[0].message.find("range of a double"), std::string::npos) << ds[0].message;
  ds.clear();
  EXPECT_FALSE(parse_json_text(R"({"a": [{"b": 1}, [2, -1e400]]})", "p.json", ds));
  EXPECT_TRUE(HasDiagnostic(ds, "/a/1/1", "number overflow parsing '-1e400'"));
}

// Issue 13 row 2: an index part beyond size_t made std::stoul throw, and the load abort.
TEST(PipelineLoad, SetIndexBeyondSizeTIsOutOfRange) {
  LoadOptions opt;
  opt.sets = {{"graphs.main.99999999999999999999.params.x", "1"}};
  auto r = load_pipeline_file(kData + "base.json", testing::test_registry(), opt);
  ASSERT_EQ(r.diagnostics.size(), 1u) << format_diagnostics(r.diagnostics);
  EXPECT_TRUE(HasDiagnostic(r.diagnostics, "/graphs/main/99999999999999999999/params/x",
                            "--set graphs.main.99999999999999999999.params.x=1: index "
                            "99999999999999999999 is out of range (array has 2 elements)"));
  const json j = {{"a", {1, 2}}};
  EXPECT_EQ(find_path(j, "a.99999999999999999999"), nullptr);
  // A repeat reference walks the pipeline the same way.
  json p = {
      {"graphs", {{"main", {{{"id", "c"}, {"op", "core.constant"}}}}}},
      {"schedule",
       {{"episode",
         {{{"graph", "main"}, {"repeat", "graphs.main.99999999999999999999.params.rows"}}}}}}};
  auto rp = load_pipeline_json(p, testing::test_registry());
  EXPECT_TRUE(HasDiagnostic(rp.diagnostics, "/schedule/episode/0/repeat", "does not name"));
}

// Issue 13 row 3: a --set value that is not UTF-8 was taken as a string; validation passed and
// writing the pipeline later threw (train aborted). It is refused, and the message shows the
// bad byte as U+FFFD so that the diagnostic itself is valid UTF-8.
TEST(PipelineLoad, SetValueOrPathThatIsNotUtf8IsRefused) {
  LoadOptions opt;
  opt.sets = {{"description", "caf\xff"}, {"meta.\xfe", "1"}};
  auto r = load_pipeline_file(kData + "base.json", testing::test_registry(), opt);
  ASSERT_EQ(r.diagnostics.size(), 2u) << format_diagnostics(r.diagnostics);
  EXPECT_TRUE(HasDiagnostic(r.diagnostics, "/description",
                            "cannot apply --set description=caf\xef\xbf\xbd: the value is not "
                            "valid UTF-8: invalid UTF-8 byte at index 3: 0xFF"));
  EXPECT_TRUE(HasDiagnostic(r.diagnostics, "/meta/\xef\xbf\xbd", "the path is not valid UTF-8"));
  EXPECT_NO_THROW((void)json(format_diagnostics(r.diagnostics)).dump());
}

// Issue 13 row 4: nesting without bound overflowed the stack of the recursive walks over the
// value (dump, copy, validation). Files, --set values and --set paths are bounded.
TEST(PipelineLoad, NestingDeeperThanTheBoundIsRefused) {
  const std::string deep = std::string(100000, '[') + std::string(100000, ']');
  Diagnostics ds;
  EXPECT_FALSE(parse_json_text(R"({"meta": {"x": )" + deep + "}}", "p.json", ds));
  ASSERT_EQ(ds.size(), 1u);
  EXPECT_EQ(ds[0].file, "p.json");
  std::string at = "/meta/x";
  for (int i = 2; i < kMaxJsonDepth; ++i) at += "/0";
  EXPECT_TRUE(HasDiagnostic(ds, at, "nest deeper than " + std::to_string(kMaxJsonDepth)));
  // The bound itself is accepted.
  const int ok_depth = kMaxJsonDepth;
  ds.clear();
  EXPECT_TRUE(
      parse_json_text(std::string(ok_depth, '[') + std::string(ok_depth, ']'), "p.json", ds));
  EXPECT_TRUE(ds.empty()) << format_diagnostics(ds);

  LoadOptions opt;
  std::string path = "meta";
  for (int i = 0; i < 65000; ++i) path += ".a";
  opt.sets = {{"description", deep}, {path, "1"}};
  auto r = load_pipeline_file(kData + "base.json", testing::test_registry(), opt);
  ASSERT_EQ(r.diagnostics.size(), 2u) << format_diagnostics(r.diagnostics);
  EXPECT_TRUE(HasDiagnostic(r.diagnostics, "/description", "the value's arrays and objects nest"));
  EXPECT_NE(r.diagnostics[1].message.find("the path has 65001 parts, more than the " +
                                          std::to_string(kMaxJsonDepth) + " levels"),
            std::string::npos)
      << r.diagnostics[1].message;
  EXPECT_LT(r.diagnostics[1].to_string().size(), 1000u);  // the path is cut in the message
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
