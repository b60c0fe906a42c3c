// Validation: every error class, asserted on JSON pointer and message.
#include <gtest/gtest.h>

#include "graph/pipeline.h"
#include "graph/testing/harness.h"
#include "graph/testing/matchers.h"

namespace mf {
namespace {

using nlohmann::json;
using testing::HasDiagnostic;

Diagnostics validate(const json& j) {
  return load_pipeline_json(j, testing::test_registry()).diagnostics;
}

json one_graph(json nodes) {
  return json{{"graphs", {{"main", std::move(nodes)}}}};
}

TEST(Validate, AcceptsAValidPipeline) {
  auto r =
      load_pipeline_json(one_graph({{{"id", "c"}, {"op", "core.constant"}},
                                    {{"id", "s"}, {"op", "core.scale"}, {"in", {{"x", "c.out"}}}}}),
                         testing::test_registry());
  EXPECT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
}

TEST(Validate, ReportsMalformedJsonWithLineAndColumn) {
  Diagnostics d;
  auto j = parse_json_text("{\n  \"a\": 1,\n  \"b\" 2\n}\n", "x.json", d);
  EXPECT_FALSE(j.has_value());
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].line, 3);
  EXPECT_GT(d[0].column, 1);
  EXPECT_NE(d[0].message.find("malformed JSON"), std::string::npos);
}

TEST(Validate, ReportsMalformedFileWithFileName) {
  auto r = load_pipeline_file(MF_SOURCE_DIR "/tests/graph/data/malformed.json",
                              testing::test_registry());
  ASSERT_EQ(r.diagnostics.size(), 1u);
  EXPECT_EQ(r.diagnostics[0].line, 4);
  EXPECT_NE(r.diagnostics[0].file.find("malformed.json"), std::string::npos);
}

// Issue 13 row 6: rows = width = 2^40 made the element count wrap to 0, and the run
// "succeeded"; validation refuses the shape, naming the node, the output and the values.
TEST(Validate, ReportsAnOutputWhoseSizeOverflows) {
  const int64_t big = int64_t{1} << 40;
  Diagnostics d = validate(one_graph(
      {{{"id", "c"}, {"op", "core.constant"}, {"params", {{"rows", big}, {"width", big}}}},
       {{"id", "s"}, {"op", "core.scale"}, {"in", {{"x", "c.out"}}}}}));
  EXPECT_TRUE(HasDiagnostic(d, "/graphs/main/0",
                            "output 'out' of shape [R, W] is too large: its size in bytes does "
                            "not fit in 64 bits (from the node's parameters or its resource's: "
                            "R = 1099511627776, W = 1099511627776)"));
}

// Issue 13 rows 5 and 15: the memory estimate refuses a pipeline whose tensors exceed the limit
// before anything is allocated, at the largest output's node, naming it and its sizes.
TEST(Validate, RefusesAPipelineEstimatedAboveTheMemoryLimit) {
  const json j = one_graph({{{"id", "c"},
                             {"op", "core.constant"},
                             {"params", {{"rows", int64_t{1000000000000}}, {"width", 1}}}},
                            {{"id", "s"}, {"op", "core.scale"}, {"in", {{"x", "c.out"}}}}});
  LoadOptions opt;
  opt.max_memory = int64_t{1} << 30;
  auto r = load_pipeline_json(j, testing::test_registry(), opt);
  EXPECT_TRUE(
      HasDiagnostic(r.diagnostics, "/graphs/main/0",
                    "the pipeline's tensors and resources need an estimated 7.3 TiB, more than the "
                    "memory limit of 1.0 GiB (--max-memory; default: the machine's "
                    "available memory); the largest: graph 'main' node 'c' output "
                    "'out' [1000000000000, 1] (R = 1000000000000, W = 1): 3.6 TiB; graph "
                    "'main' node 's' output 'y' [1000000000000, 1] (R = 1000000000000, W "
                    "= 1): 3.6 TiB"));
  EXPECT_EQ(r.diagnostics.size(), 1u);
  // The same pipeline with a small enough size, or no limit, validates.
  opt.max_memory = 8000;  // 1000 rows x 2 outputs x 4 bytes
  json small = j;
  small["graphs"]["main"][0]["params"]["rows"] = 1000;
  EXPECT_TRUE(load_pipeline_json(small, testing::test_registry(), opt).ok());
  opt.max_memory = 7999;
  EXPECT_FALSE(load_pipeline_json(small, testing::test_registry(), opt).ok());
  EXPECT_TRUE(load_pipeline_json(j, testing::test_registry()).ok());
}

TEST(Validate, ReportsUnknownTopLevelKeyWithNearestName) {
  json j = one_graph({{{"id", "c"}, {"op", "core.constant"}}});
  j["shedule"] = json::object();
  auto d = validate(j);
  EXPECT_TRUE(HasDiagnostic(d, "/shedule", "unknown key 'shedule'"));
  EXPECT_NE(d[0].expected.find("schedule"), std::string::npos);
}

TEST(Validate, ReportsUnknownNodeKey) {
  auto d = validate(one_graph({{{"id", "c"}, {"op", "core.constant"}, {"parms", json::object()}}}));
  EXPECT_TRUE(HasDiagnostic(d, "/graphs/main/0/parms", "unknown key 'parms'"));
}

TEST(Validate, ReportsUnknownOperatorWithNearestNames) {
  auto d = validate(one_graph({{{"id", "c"}, {"op", "core.constnt"}}}));
  ASSERT_TRUE(HasDiagnostic(d, "/graphs/main/0/op", "unknown operator 'core.constnt'"));
  EXPECT_NE(d[0].expected.find("core.constant"), std::string::npos);
  EXPECT_EQ(d[0].node, "c");
}

TEST(Validate, ReportsUnknownResourceType) {
  json j = one_graph({{{"id", "c"}, {"op", "core.constant"}}});
  j["resources"] = {{"acc", {{"type", "core.acumulator"}}}};
  auto d = validate(j);
  ASSERT_TRUE(HasDiagnostic(d, "/resources/acc/type", "unknown resource type"));
  EXPECT_NE(d[0].expected.find("core.accumulator"), std::string::npos);
}

TEST(Validate, ReportsUnknownParameterWithNearest) {
  auto d =
      validate(one_graph({{{"id", "c"}, {"op", "core.constant"}, {"params", {{"valeu", 1}}}}}));
  ASSERT_TRUE(HasDiagnostic(d, "/graphs/main/0/params/valeu", "unknown parameter 'valeu'"));
  EXPECT_NE(d[0].expected.find("value"), std::string::npos);
  EXPECT_EQ(d[0].param, "valeu");
}

TEST(Validate, ReportsMissingRequiredParameter) {
  auto d = validate(one_graph({{{"id", "p"}, {"op", "testing.probe"}}}));
  EXPECT_TRUE(HasDiagnostic(d, "/graphs/main/0/params", "missing required parameter 'party'"));
}

TEST(Validate, ReportsWrongParameterType) {
  auto d =
      validate(one_graph({{{"id", "c"}, {"op", "core.constant"}, {"params", {{"rows", "many"}}}}}));
  ASSERT_TRUE(HasDiagnostic(d, "/graphs/main/0/params/rows", "bad value for parameter 'rows'"));
  EXPECT_NE(d[0].found.find("string"), std::string::npos);
}

TEST(Validate, ReportsValueOutOfRangeWithExpectedRange) {
  auto d = validate(one_graph({{{"id", "c"}, {"op", "core.constant"}, {"params", {{"rows", 0}}}}}));
  ASSERT_TRUE(HasDiagnostic(d, "/graphs/main/0/params/rows", "value out of range"));
  EXPECT_EQ(d[0].expected, "int in [1, inf]");
  EXPECT_EQ(d[0].found, "int 0");
}

TEST(Validate, ReportsResourceParameterOutOfRange) {
  json j = one_graph({{{"id", "c"}, {"op", "core.constant"}}});
  j["resources"] = {{"acc", {{"type", "core.accumulator"}, {"params", {{"width", -1}}}}}};
  EXPECT_TRUE(HasDiagnostic(validate(j), "/resources/acc/params/width", "value out of range"));
}

TEST(Validate, ReportsUnconnectedInput) {
  auto d = validate(one_graph({{{"id", "s"}, {"op", "core.scale"}}}));
  ASSERT_TRUE(HasDiagnostic(d, "/graphs/main/0/in", "input 'x' is not connected"));
  EXPECT_EQ(d[0].port, "x");
}

TEST(Validate, ReportsDoublyBoundInput) {
  Diagnostics d;
  parse_json_text(R"({"graphs": {"main": [{"id": "s", "op": "core.scale",
                     "in": {"x": "a.out", "x": "b.out"}}]}})",
                  "f.json", d);
  EXPECT_TRUE(HasDiagnostic(d, "/graphs/main/0/in/x", "input 'x' is bound twice"));
}

TEST(Validate, ReportsUnknownInputPortAndUnknownSource) {
  auto d = validate(one_graph({{{"id", "c"}, {"op", "core.constant"}},
                               {{"id", "s"}, {"op", "core.scale"}, {"in", {{"z", "c.out"}}}},
                               {{"id", "t"}, {"op", "core.scale"}, {"in", {{"x", "nope.out"}}}},
                               {{"id", "u"}, {"op", "core.scale"}, {"in", {{"x", "c.outt"}}}}}));
  EXPECT_TRUE(HasDiagnostic(d, "/graphs/main/1/in/z", "has no input port 'z'"));
  EXPECT_TRUE(HasDiagnostic(d, "/graphs/main/2/in/x", "reads unknown node 'nope'"));
  EXPECT_TRUE(HasDiagnostic(d, "/graphs/main/3/in/x", "has no output port 'outt'"));
}

TEST(Validate, ReportsTypeMismatch) {
  auto d = validate(one_graph({{{"id", "k"}, {"op", "core.counter"}},
                               {{"id", "s"}, {"op", "core.scale"}, {"in", {{"x", "k.count"}}}}}));
  ASSERT_TRUE(HasDiagnostic(d, "/graphs/main/1/in/x", "type mismatch on input 'x'"));
  EXPECT_EQ(d[0].expected, "tensor.f32");
  EXPECT_EQ(d[0].found, "scalar.f64");
}

TEST(Validate, ReportsShapeMismatch) {
  auto d = validate(
      one_graph({{{"id", "a"}, {"op", "core.constant"}, {"params", {{"rows", 3}, {"width", 2}}}},
                 {{"id", "b"}, {"op", "core.constant"}, {"params", {{"rows", 4}, {"width", 2}}}},
                 {{"id", "s"}, {"op", "core.add"}, {"in", {{"a", "a.out"}, {"b", "b.out"}}}}}));
  ASSERT_TRUE(HasDiagnostic(d, "/graphs/main/2/in/b", "shape mismatch on input 'b'"));
  EXPECT_EQ(d[0].expected, "[3, 2]");
  EXPECT_EQ(d[0].found, "[4, 2]");
}

TEST(Validate, ReportsShapeMismatchAgainstResourceBoundSymbols) {
  json j = one_graph({{{"id", "c"}, {"op", "core.constant"}, {"params", {{"rows", 5}}}},
                      {{"id", "st"}, {"op", "core.accumulate"}, {"in", {{"x", "c.out"}}}}});
  j["resources"] = {{"acc", {{"type", "core.accumulator"}, {"params", {{"rows", 6}}}}}};
  EXPECT_TRUE(HasDiagnostic(validate(j), "/graphs/main/1/in/x", "shape mismatch"));
}

TEST(Validate, ReportsDuplicateIds) {
  auto d = validate(
      one_graph({{{"id", "c"}, {"op", "core.constant"}}, {{"id", "c"}, {"op", "core.constant"}}}));
  ASSERT_TRUE(HasDiagnostic(d, "/graphs/main/1/id", "duplicate node id 'c'"));
  EXPECT_EQ(d[0].found, "also at /graphs/main/0");
}

TEST(Validate, ReportsCycleAsPath) {
  auto d = validate(one_graph({{{"id", "a"}, {"op", "core.scale"}, {"in", {{"x", "b.y"}}}},
                               {{"id", "b"}, {"op", "core.scale"}, {"in", {{"x", "a.y"}}}}}));
  ASSERT_TRUE(HasDiagnostic(d, "/graphs/main", "cycle in graph 'main': a -> b -> a"));
}

TEST(Validate, DelayedEdgeBreaksCycle) {
  auto d =
      validate(one_graph({{{"id", "c"}, {"op", "core.constant"}},
                          {{"id", "a"},
                           {"op", "core.add"},
                           {"in", {{"a", "c.out"}, {"b", {{"from", "a.sum"}, {"delay", 1}}}}}}}));
  EXPECT_TRUE(d.empty()) << format_diagnostics(d);
}

TEST(Validate, ReportsUnsupportedDelay) {
  auto d =
      validate(one_graph({{{"id", "c"}, {"op", "core.constant"}},
                          {{"id", "a"},
                           {"op", "core.add"},
                           {"in", {{"a", "c.out"}, {"b", {{"from", "a.sum"}, {"delay", 3}}}}}}}));
  EXPECT_TRUE(HasDiagnostic(d, "/graphs/main/1/in/b/delay", "unsupported delay"));
}

json race_pipeline(bool ordered) {
  json j = one_graph({{{"id", "c"}, {"op", "core.constant"}},
                      {{"id", "w"}, {"op", "core.accumulate"}, {"in", {{"x", "c.out"}}}},
                      {{"id", "r"}, {"op", "core.read_accumulator"}}});
  if (ordered) {
    // r runs after w through a data edge: w has no outputs, so order via a delay-free chain.
    j["graphs"]["main"][2] = {{"id", "r"}, {"op", "core.read_accumulator"}};
    j["graphs"]["main"][1]["in"]["x"] = "r.value";
  }
  j["resources"] = {{"acc", {{"type", "core.accumulator"}}}};
  return j;
}

TEST(Validate, ReportsResourceRace) {
  auto d = validate(race_pipeline(false));
  ASSERT_TRUE(HasDiagnostic(d, "/graphs/main/2/uses/acc", "resource race on 'acc'"));
  EXPECT_NE(d[0].message.find("'w' (write) and 'r' (read)"), std::string::npos);
}

TEST(Validate, AcceptsResourceAccessOrderedByAPath) {
  auto d = validate(race_pipeline(true));
  EXPECT_TRUE(d.empty()) << format_diagnostics(d);
}

TEST(Validate, ReportsUnknownAndMistypedResourceBindings) {
  json j = one_graph({{{"id", "c"}, {"op", "core.constant"}},
                      {{"id", "w"},
                       {"op", "core.accumulate"},
                       {"in", {{"x", "c.out"}}},
                       {"uses", {{"acc", "ac"}}}},
                      {{"id", "p"},
                       {"op", "testing.probe"},
                       {"params", {{"party", 0}}},
                       {"uses", {{"rendezvous", "acc"}}}}});
  j["resources"] = {{"acc", {{"type", "core.accumulator"}}}};
  auto d = validate(j);
  EXPECT_TRUE(HasDiagnostic(d, "/graphs/main/1/uses/acc", "unknown resource 'ac'"));
  EXPECT_TRUE(HasDiagnostic(d, "/graphs/main/2/uses/rendezvous", "has the wrong type"));
}

TEST(Validate, ReportsUnboundResourceSlot) {
  auto d = validate(one_graph({{{"id", "r"}, {"op", "core.read_accumulator"}}}));
  EXPECT_TRUE(HasDiagnostic(d, "/graphs/main/0/uses", "resource slot 'acc' is not bound"));
}

TEST(Validate, ReportsBadScheduleEntries) {
  json j = one_graph({{{"id", "c"}, {"op", "core.constant"}}});
  j["schedule"] = {
      {"episodes", 2},
      {"episode", json::array({"mian", {{"graph", "main"}, {"repeat", "resources.x.params.n"}}})},
      {"every", json::array({{{"episodes", 0}, {"run", json::array({"main"})}}})}};
  auto d = validate(j);
  EXPECT_TRUE(HasDiagnostic(d, "/schedule/episode/0", "unknown graph 'mian'"));
  EXPECT_TRUE(HasDiagnostic(d, "/schedule/episode/1/repeat", "does not name an integer"));
  EXPECT_TRUE(HasDiagnostic(d, "/schedule/every/0/episodes", "bad 'every' period"));
}

TEST(Validate, ReportsAllProblemsAtOnce) {
  json j = one_graph({{{"id", "c"}, {"op", "core.constnt"}},
                      {{"id", "s"}, {"op", "core.scale"}, {"params", {{"factr", 2}}}}});
  j["threads"] = 0;
  auto d = validate(j);
  EXPECT_TRUE(HasDiagnostic(d, "/threads", "bad value for 'threads'"));
  EXPECT_TRUE(HasDiagnostic(d, "/graphs/main/0/op", "unknown operator"));
  EXPECT_TRUE(HasDiagnostic(d, "/graphs/main/1/params/factr", "unknown parameter"));
  EXPECT_TRUE(HasDiagnostic(d, "/graphs/main/1/in", "not connected"));
}

TEST(Validate, ReportsPluginsWithoutLoader) {
  json j = one_graph({{{"id", "c"}, {"op", "core.constant"}}});
  j["plugins"] = {"gacrl"};
  EXPECT_TRUE(HasDiagnostic(validate(j), "/plugins/0", "plugin 'gacrl' cannot be loaded"));
}

TEST(Validate, AsksThePluginLoaderForEachPlugin) {
  json j = one_graph({{{"id", "c"}, {"op", "core.constant"}}});
  j["plugins"] = {"a", "b"};
  std::vector<std::string> asked;
  LoadOptions opt;
  opt.load_plugin = [&](const std::string& n, Registry&) {
    asked.push_back(n);
    return n == "a" ? Status() : Status::error("no such plugin");
  };
  auto r = load_pipeline_json(j, testing::test_registry(), opt);
  EXPECT_EQ(asked, (std::vector<std::string>{"a", "b"}));
  EXPECT_TRUE(HasDiagnostic(r.diagnostics, "/plugins/1", "failed to load: no such plugin"));
}

// Plugin problems come in list order, whether a name is not a string or fails to load.
TEST(Validate, ReportsPluginProblemsInListOrder) {
  json j = one_graph({{{"id", "c"}, {"op", "core.constant"}}});
  j["plugins"] = json::array({"broken", 7, "fine"});
  LoadOptions opt;
  opt.load_plugin = [](const std::string& n, Registry&) {
    return n == "fine" ? Status() : Status::error("no such plugin");
  };
  auto r = load_pipeline_json(j, testing::test_registry(), opt);
  ASSERT_EQ(r.diagnostics.size(), 2u);
  EXPECT_EQ(r.diagnostics[0].pointer, "/plugins/0");
  EXPECT_EQ(r.diagnostics[0].message, "plugin 'broken' failed to load: no such plugin");
  EXPECT_EQ(r.diagnostics[1].pointer, "/plugins/1");
  EXPECT_EQ(r.diagnostics[1].message, "plugin name must be a string");
  EXPECT_EQ(r.merged["plugins"].size(), 3u);
}

}  // namespace
}  // namespace mf
