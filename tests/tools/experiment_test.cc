// The experiment format (tools/report/experiment.h): a valid file, and every kind of problem
// reported at once with its JSON pointer.
#include "tools/report/experiment.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

namespace mf::report {
namespace {

namespace fs = std::filesystem;
using nlohmann::ordered_json;

const std::string kPipelines = std::string(MF_SOURCE_DIR) + "/pipelines";

ordered_json valid() {
  return ordered_json::parse(R"({
    "format": "marlflow-experiment", "version": 1, "name": "t", "seeds": [1, 2],
    "runs": [{"label": "MAPPO", "pipeline": "mappo_smoke.json",
              "set": ["resources.env.params.envs=4"]},
             {"label": "IPPO", "pipeline": "ippo_smoke.json", "seeds": [7]}],
    "references": [{"label": "random", "pipeline": "random.json"}]})");
}

// The diagnostics of parsing `j` as if it were pipelines/x.json, as "pointer: message" lines.
std::vector<std::string> problems_of(const ordered_json& j, int seeds = 0) {
  Diagnostics d;
  parse_experiment(j, kPipelines + "/x.json", seeds, &d);
  std::vector<std::string> out;
  for (const auto& p : d) out.push_back(p.pointer + ": " + p.message);
  return out;
}

bool has(const std::vector<std::string>& problems, const std::string& pointer,
         const std::string& words) {
  for (const auto& p : problems)
    if (p.rfind(pointer + ": ", 0) == 0 && p.find(words) != std::string::npos) return true;
  return false;
}

TEST(Experiment, AValidFileGivesItsRunsInOrder) {
  Diagnostics d;
  const Experiment ex = parse_experiment(valid(), kPipelines + "/x.json", 0, &d);
  ASSERT_TRUE(d.empty()) << format_diagnostics(d);
  EXPECT_EQ(ex.name, "t");
  EXPECT_EQ(ex.record, 3);
  ASSERT_EQ(ex.runs.size(), 3u);
  EXPECT_EQ(ex.runs[0].label, "MAPPO");
  EXPECT_EQ(ex.runs[0].pipeline, kPipelines + "/mappo_smoke.json");  // relative to the file
  EXPECT_EQ(ex.runs[0].sets, std::vector<std::string>{"resources.env.params.envs=4"});
  EXPECT_EQ(ex.runs[0].seeds, (std::vector<uint64_t>{1, 2}));
  EXPECT_EQ(ex.runs[1].seeds, std::vector<uint64_t>{7});  // its own seeds
  EXPECT_FALSE(ex.runs[1].reference);
  EXPECT_TRUE(ex.runs[2].reference);
  EXPECT_EQ(ex.runs[2].pointer, "/references/0");
}

TEST(Experiment, SeedsOverrideGivesOneToKToRunsWhileReferencesKeepTheirOwn) {
  ordered_json j = valid();
  j["references"][0]["seeds"] = {5};
  Diagnostics d;
  const Experiment ex = parse_experiment(j, kPipelines + "/x.json", 4, &d);
  ASSERT_TRUE(d.empty()) << format_diagnostics(d);
  EXPECT_EQ(ex.runs[0].seeds, (std::vector<uint64_t>{1, 2, 3, 4}));
  EXPECT_EQ(ex.runs[1].seeds, (std::vector<uint64_t>{1, 2, 3, 4}));
  EXPECT_EQ(ex.runs[2].seeds, std::vector<uint64_t>{5});
}

TEST(Experiment, EveryProblemIsReportedWithItsPointer) {
  ordered_json j = valid();
  j["version"] = 2;
  j["colour"] = "red";
  j["runs"][0]["sed"] = 1;
  j["runs"][0]["set"] = {"no-equals-sign", 3};
  j["runs"][1]["label"] = "MAPPO";
  j["runs"][1]["seeds"] = {1, 1, -2};
  j["references"][0]["pipeline"] = "missing.json";
  j["references"][0].erase("label");
  const auto p = problems_of(j);
  EXPECT_TRUE(has(p, "/version", "unsupported")) << ::testing::PrintToString(p);
  EXPECT_TRUE(has(p, "/colour", "unknown key 'colour'"));
  EXPECT_TRUE(has(p, "/runs/0/sed", "unknown key 'sed'"));
  EXPECT_TRUE(has(p, "/runs/0/set/0", "path=value"));
  EXPECT_TRUE(has(p, "/runs/0/set/1", "path=value"));
  EXPECT_TRUE(has(p, "/runs/1/label", "used twice"));
  EXPECT_TRUE(has(p, "/runs/1/seeds/1", "listed twice"));
  EXPECT_TRUE(has(p, "/runs/1/seeds/2", "non-negative integer"));
  EXPECT_TRUE(has(p, "/references/0/pipeline", "missing.json"));
  EXPECT_TRUE(has(p, "/references/0", "missing key 'label'"));
  EXPECT_EQ(p.size(), 10u) << ::testing::PrintToString(p);
}

TEST(Experiment, StructuralProblems) {
  EXPECT_TRUE(has(problems_of(ordered_json::array()), "", "must be a JSON object"));
  ordered_json j = valid();
  j["format"] = "marlflow-pipeline";
  j["runs"] = ordered_json::array();
  j["name"] = "a/b";
  const auto p = problems_of(j);
  EXPECT_TRUE(has(p, "/format", "not an experiment file"));
  EXPECT_TRUE(has(p, "/runs", "non-empty array"));
  EXPECT_TRUE(has(p, "/name", "output folder"));
  ordered_json k = valid();
  k.erase("seeds");
  k["runs"][0]["label"] = "has space";
  const auto q = problems_of(k);
  EXPECT_TRUE(has(q, "/runs/0", "no seeds"));
  EXPECT_TRUE(has(q, "/runs/0/label", "run folders"));
  EXPECT_FALSE(has(q, "/runs/1", "no seeds"));  // it has its own
}

TEST(Experiment, MalformedJsonNamesTheLineAndColumn) {
  const fs::path file = fs::temp_directory_path() / ("mf_experiment_" + std::to_string(::getpid()));
  std::ofstream(file) << "{\n  \"name\": \"x\",\n  oops\n}\n";
  Diagnostics d;
  load_experiment(file.string(), 0, &d);
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].line, 3);
  EXPECT_NE(d[0].message.find("malformed JSON"), std::string::npos);
  fs::remove(file);
  Diagnostics missing;
  load_experiment("/nonexistent/e.json", 0, &missing);
  ASSERT_EQ(missing.size(), 1u);
  EXPECT_EQ(missing[0].file, "/nonexistent/e.json");
}

TEST(Experiment, TheShippedReportExperimentIsValid) {
  Diagnostics d;
  const Experiment ex =
      load_experiment(std::string(MF_SOURCE_DIR) + "/experiments/report.json", 0, &d);
  ASSERT_TRUE(d.empty()) << format_diagnostics(d);
  std::vector<std::string> labels;
  for (const auto& r : ex.runs)
    if (!r.reference) labels.push_back(r.label);
  EXPECT_EQ(labels, (std::vector<std::string>{"GACRL", "QMIX", "MAPPO", "IPPO", "MAPPO-entity",
                                              "IPPO-entity", "QMIX-entity"}));
}

}  // namespace
}  // namespace mf::report
