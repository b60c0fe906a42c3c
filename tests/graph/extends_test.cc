// "extends": node lists merge by node id (override, add, remove, delete a key), diagnostics for
// ids the base lacks, chains, and --set applied after the merge.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "graph/json_util.h"
#include "graph/pipeline.h"
#include "graph/pipeline_extends.h"
#include "graph/testing/harness.h"
#include "graph/testing/matchers.h"

namespace mf {
namespace {

using nlohmann::json;
using testing::HasDiagnostic;
namespace fs = std::filesystem;

// A base with one graph of four nodes; derived files state only their differences.
const json kBase = json::parse(R"({
  "pipeline": "base", "seed": 1,
  "resources": {"acc": {"type": "core.accumulator", "params": {"rows": 10, "width": 2}}},
  "graphs": {"main": [
    {"id": "src", "op": "core.constant", "params": {"rows": 10, "width": 2, "value": 1.0}},
    {"id": "scaled", "op": "core.scale", "in": {"x": "src.out"}, "params": {"factor": 3.0},
     "doc": "a scaled copy"},
    {"id": "store", "op": "core.accumulate", "in": {"x": "scaled.y"}},
    {"id": "total", "op": "core.sum_rows", "in": {"x": "src.out"}}
  ]},
  "schedule": {"episodes": 2, "episode": [{"graph": "main", "repeat": 3}]}
})");

// Writes pipeline files into a directory of its own per test.
class Extends : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / ("mf_extends_test_" + std::string(info->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    write("base.json", kBase);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string write(const std::string& name, const json& j) {
    std::ofstream(dir_ / name) << j.dump(2);
    return (dir_ / name).string();
  }
  LoadResult load(const std::string& name, const LoadOptions& opt = {}) {
    return load_pipeline_file((dir_ / name).string(), testing::test_registry(), opt);
  }
  static std::vector<std::string> ids(const Pipeline& p) {
    std::vector<std::string> out;
    for (const auto& n : p.graphs[0].nodes) out.push_back(n.id);
    return out;
  }
  static json derived(const json& main_nodes) {
    return {{"extends", "base.json"}, {"graphs", {{"main", main_nodes}}}};
  }

  fs::path dir_;
};

TEST_F(Extends, OverrideByIdMergesFieldsInPlace) {
  write("child.json", derived(json::parse(R"([{"id": "src", "params": {"value": 2.0}}])")));
  auto r = load("child.json");
  ASSERT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
  EXPECT_EQ(ids(*r.pipeline), (std::vector<std::string>{"src", "scaled", "store", "total"}));
  const NodeSpec& src = r.pipeline->graphs[0].nodes[0];
  EXPECT_EQ(src.op, "core.constant");   // kept from the base
  EXPECT_EQ(src.params["value"], 2.0);  // overridden
  EXPECT_EQ(src.params["rows"], 10);    // params deep-merge
  EXPECT_EQ(src.params["width"], 2);
}

TEST_F(Extends, OverrideCanReplaceTheOperatorAndAnInput) {
  write("child.json", derived(json::parse(
                          R"([{"id": "store", "in": {"x": "src.out"}},
                              {"id": "total", "op": "core.scale", "in": {"x": "src.out"}}])")));
  auto r = load("child.json");
  ASSERT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
  EXPECT_EQ(ids(*r.pipeline), (std::vector<std::string>{"src", "scaled", "store", "total"}));
  EXPECT_EQ(r.merged["graphs"]["main"][2]["in"]["x"], "src.out");
  EXPECT_EQ(r.pipeline->graphs[0].nodes[3].op, "core.scale");
}

TEST_F(Extends, NodeWithOpAndNewIdIsAppendedInDerivedOrder) {
  write("child.json", derived(json::parse(
                          R"([{"id": "late", "op": "core.sum_rows", "in": {"x": "scaled.y"}},
                              {"id": "src", "params": {"value": 4.0}},
                              {"id": "later", "op": "core.sum_rows", "in": {"x": "late.sum"}}])")));
  auto r = load("child.json");
  ASSERT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
  EXPECT_EQ(ids(*r.pipeline),
            (std::vector<std::string>{"src", "scaled", "store", "total", "late", "later"}));
  EXPECT_EQ(r.pipeline->graphs[0].nodes[0].params["value"], 4.0);
}

TEST_F(Extends, RemoveMarkerDropsTheNode) {
  write("child.json", derived(json::parse(R"([{"id": "total", "$remove": true}])")));
  auto r = load("child.json");
  ASSERT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
  EXPECT_EQ(ids(*r.pipeline), (std::vector<std::string>{"src", "scaled", "store"}));
}

TEST_F(Extends, NullDeletesOneKeyOfANode) {
  write("child.json",
        derived(json::parse(R"([{"id": "scaled", "params": {"factor": null}, "doc": null}])")));
  auto r = load("child.json");
  ASSERT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
  const json& scaled = r.merged["graphs"]["main"][1];
  EXPECT_FALSE(scaled["params"].contains("factor"));
  EXPECT_FALSE(scaled.contains("doc"));
  EXPECT_EQ(scaled["in"]["x"], "src.out");                          // untouched
  EXPECT_EQ(r.pipeline->graphs[0].nodes[1].params["factor"], 1.0);  // the contract's default
}

TEST_F(Extends, UnknownIdWithoutOpListsTheBaseIds) {
  std::string child = write("child.json", derived(json::parse(R"([{"id": "total", "params": {}},
                                                   {"id": "sorce", "params": {"value": 2.0}}])")));
  auto r = load("child.json");
  ASSERT_FALSE(r.ok());
  ASSERT_TRUE(
      HasDiagnostic(r.diagnostics, "/graphs/main/1/id", "an override (a node without 'op')"));
  for (const auto& d : r.diagnostics) {
    if (d.pointer != "/graphs/main/1/id") continue;
    EXPECT_EQ(d.file, child);  // the derived file, where the mistake is
    EXPECT_EQ(d.node, "sorce");
    EXPECT_NE(d.expected.find("src, scaled, store, total"), std::string::npos) << d.expected;
    EXPECT_EQ(d.found, "'sorce'");
  }
  EXPECT_EQ(r.diagnostics.size(), 1u) << format_diagnostics(r.diagnostics);
}

TEST_F(Extends, RemoveMarkerOnUnknownIdIsReported) {
  write("child.json", derived(json::parse(R"([{"id": "totl", "$remove": true}])")));
  auto r = load("child.json");
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(HasDiagnostic(r.diagnostics, "/graphs/main/0/id", "cannot remove it"));
  ASSERT_EQ(r.diagnostics.size(), 1u);
  EXPECT_NE(r.diagnostics[0].expected.find("src, scaled, store, total"), std::string::npos);
}

TEST_F(Extends, RemoveMarkerTakesNothingElse) {
  write("child.json", derived(json::parse(
                          R"([{"id": "total", "$remove": true, "op": "core.stats"},
                              {"id": "store", "$remove": false}])")));
  auto r = load("child.json");
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(HasDiagnostic(r.diagnostics, "/graphs/main/0/$remove", "remove marker"));
  EXPECT_TRUE(HasDiagnostic(r.diagnostics, "/graphs/main/1/$remove", "remove marker"));
}

TEST_F(Extends, IdTwiceInOneListAndMissingIdAreReported) {
  write("child.json", derived(json::parse(R"([{"id": "src", "params": {"value": 2.0}},
                                              {"id": "src", "params": {"value": 3.0}},
                                              {"op": "core.stats"}])")));
  auto r = load("child.json");
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(HasDiagnostic(r.diagnostics, "/graphs/main/1/id", "appears twice"));
  EXPECT_TRUE(HasDiagnostic(r.diagnostics, "/graphs/main/2", "needs a string 'id'"));
}

TEST_F(Extends, GraphTheBaseLacksTakesOnlyAdditions) {
  json child = {{"extends", "base.json"},
                {"graphs", {{"extra", json::parse(R"([{"id": "c", "op": "core.constant"},
                                            {"id": "d", "params": {}}])")}}}};
  write("child.json", child);
  auto r = load("child.json");
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(
      HasDiagnostic(r.diagnostics, "/graphs/extra/1/id", "an override (a node without 'op')"));
  ASSERT_EQ(r.diagnostics.size(), 1u) << format_diagnostics(r.diagnostics);
  EXPECT_NE(r.diagnostics[0].expected.find("has no graph 'extra'"), std::string::npos);
}

TEST_F(Extends, ChainsApplyInOrder) {
  write("middle.json", derived(json::parse(
                           R"([{"id": "extra", "op": "core.sum_rows", "in": {"x": "scaled.y"}},
                               {"id": "src", "params": {"value": 2.0}}])")));
  write("child.json", json::parse(R"({"extends": "middle.json", "graphs": {"main": [
          {"id": "extra", "in": {"x": "src.out"}},
          {"id": "total", "$remove": true},
          {"id": "src", "params": {"width": 2}}]}})"));
  auto r = load("child.json");
  ASSERT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
  EXPECT_EQ(ids(*r.pipeline), (std::vector<std::string>{"src", "scaled", "store", "extra"}));
  EXPECT_EQ(r.pipeline->graphs[0].nodes[0].params["value"], 2.0);  // from the middle file
  EXPECT_EQ(r.merged["graphs"]["main"][3]["in"]["x"], "src.out");  // the child's override
}

TEST_F(Extends, BaseNodeListUntouchedWithoutGraphs) {
  write("child.json", json::parse(R"({"extends": "base.json", "schedule": {"episodes": 5}})"));
  auto r = load("child.json");
  ASSERT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
  EXPECT_EQ(r.merged["graphs"], kBase["graphs"]);
  EXPECT_EQ(r.pipeline->schedule.episodes, 5);
}

TEST_F(Extends, OtherArraysStillReplace) {
  write("child.json",
        json::parse(R"({"extends": "base.json", "schedule": {"episode": ["main", "main"]}})"));
  auto r = load("child.json");
  ASSERT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
  EXPECT_EQ(r.merged["schedule"]["episode"], json::parse(R"(["main", "main"])"));
}

TEST_F(Extends, SetAppliesAfterTheMerge) {
  write("child.json", derived(json::parse(
                          R"([{"id": "src", "params": {"value": 2.0}},
                              {"id": "late", "op": "core.sum_rows", "in": {"x": "scaled.y"}}])")));
  LoadOptions opt;
  opt.sets = {{"graphs.main.src.params.value", "5"}, {"graphs.main.4.in.x", "src.out"}};
  auto r = load("child.json", opt);
  ASSERT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
  EXPECT_EQ(r.pipeline->graphs[0].nodes[0].params["value"], 5.0);
  EXPECT_EQ(r.merged["graphs"]["main"][4]["id"], "late");  // index 4: the appended node
  EXPECT_EQ(r.merged["graphs"]["main"][4]["in"]["x"], "src.out");
}

// Issue 13 row 7: "extends" of /dev/zero or of a FIFO read without end (a hang, memory without
// bound); only regular files up to a size bound are read, and a FIFO is never opened.
TEST_F(Extends, BaseThatIsNotARegularFileIsRefusedWithoutReadingIt) {
  ASSERT_EQ(::mkfifo((dir_ / "fifo.json").c_str(), 0600), 0);
  for (const std::string& base : {std::string("/dev/zero"), std::string("fifo.json")}) {
    write("child.json", {{"extends", base}});
    auto r = load("child.json");
    ASSERT_EQ(r.diagnostics.size(), 1u) << base;
    EXPECT_TRUE(HasDiagnostic(r.diagnostics, "/extends", "is not a regular file"));
    EXPECT_NE(
        r.diagnostics[0].message.find(base == "fifo.json" ? "(a FIFO)" : "(a character device)"),
        std::string::npos)
        << r.diagnostics[0].message;
  }
  std::ofstream(dir_ / "huge.json") << std::string(kMaxPipelineFileBytes + 1, ' ');
  write("child.json", {{"extends", "huge.json"}});
  EXPECT_TRUE(HasDiagnostic(load("child.json").diagnostics, "/extends",
                            "has more than " + std::to_string(kMaxPipelineFileBytes) + " bytes"));
  // The pipeline file itself is read the same way.
  auto r = load_pipeline_file("/dev/zero", testing::test_registry());
  EXPECT_TRUE(
      HasDiagnostic(r.diagnostics, "", "cannot read pipeline file: it is not a regular file"));
}

// Issue 13 row 16: a directory was reported as "malformed JSON", and a base that is not an object
// was silently dropped by the merge.
TEST_F(Extends, DirectoryOrNonObjectBaseIsRefusedByName) {
  fs::create_directories(dir_ / "sub");
  write("child.json", {{"extends", "sub"}});
  auto r = load("child.json");
  ASSERT_EQ(r.diagnostics.size(), 1u) << format_diagnostics(r.diagnostics);
  EXPECT_TRUE(HasDiagnostic(
      r.diagnostics, "/extends",
      "cannot read base pipeline '" + (dir_ / "sub").string() + "': it is a directory"));
  write("list.json", json::array({1, 2}));
  write("child.json", {{"extends", "list.json"}, {"graphs", kBase["graphs"]}});
  r = load("child.json");
  ASSERT_EQ(r.diagnostics.size(), 1u) << format_diagnostics(r.diagnostics);
  EXPECT_TRUE(
      HasDiagnostic(r.diagnostics, "/extends",
                    "base pipeline '" + (dir_ / "list.json").string() + "' is not a JSON object"));
  EXPECT_EQ(r.diagnostics[0].found, "array");
}

}  // namespace
}  // namespace mf
