// `marlflow compare` as the real binary on the smoke pipelines: it trains what is missing, a
// second run trains nothing and writes the same results, an interrupted run is resumed to the
// numbers of an uninterrupted one, a changed override retrains, and bad experiments are refused
// before anything is trained, runs start slowest label first after one of each; `marlflow
// sweep` runs a grid as one label per point.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "tests/tools/cli_process.h"

namespace {

namespace fs = std::filesystem;
using mf::testing::read_file;
using mf::testing::run_marlflow;
using nlohmann::json;

std::string pipeline(const std::string& name) {
  return std::string(MF_SOURCE_DIR) + "/pipelines/" + name;
}

class CompareCli : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    tmp_ = fs::temp_directory_path() /
           ("mf_compare_cli_" + std::to_string(::getpid()) + "_" + info->name());
    fs::remove_all(tmp_);
    fs::create_directories(tmp_);
  }
  void TearDown() override { fs::remove_all(tmp_); }

  // An experiment of MAPPO (seeds 1, 2) and IPPO (seed 1) smoke runs and a random reference.
  json experiment() const {
    return json::parse(R"({"format": "marlflow-experiment", "version": 1, "name": "smoke",
      "seeds": [1, 2], "record": 2,
      "runs": [{"label": "MAPPO", "pipeline": ")" +
                       pipeline("mappo_smoke.json") + R"("},
               {"label": "IPPO", "pipeline": ")" +
                       pipeline("ippo_smoke.json") + R"(",
                "seeds": [1]}],
      "references": [{"label": "random", "pipeline": ")" +
                       pipeline("random.json") + R"(",
                      "seeds": [1],
                      "set": ["resources.env.params.envs=8", "evaluation.episodes=8"]}]})");
  }
  std::string write_experiment(const json& j) {
    const fs::path f = tmp_ / ("experiment" + std::to_string(files_++) + ".json");
    std::ofstream(f) << j.dump(2);
    return f.string();
  }
  mf::testing::CliOutcome compare(const std::string& file, const std::string& out) {
    return run_marlflow({"compare", file, "--out", out, "--jobs", "2"},
                        tmp_ / ("compare" + std::to_string(runs_++)));
  }
  mf::testing::CliOutcome marlflow(const std::vector<std::string>& args) {
    return run_marlflow(args, tmp_ / ("cmd" + std::to_string(runs_++)));
  }
  static std::vector<std::string> actions(const fs::path& out) {
    std::vector<std::string> a;
    const json log = json::parse(read_file(out / "compare.json"));
    for (const auto& r : log["runs"])
      a.push_back(r["label"].get<std::string>() + "/" + std::to_string(r["seed"].get<int>()) + ":" +
                  r["action"].get<std::string>());
    return a;
  }

  fs::path tmp_;
  int files_ = 0, runs_ = 0;
};

TEST_F(CompareCli, TrainsWhatIsMissingThenReusesEverything) {
  const std::string file = write_experiment(experiment());
  const fs::path out = tmp_ / "out";
  auto first = compare(file, out.string());
  ASSERT_EQ(first.code, 0) << first.err << first.out;
  EXPECT_EQ(actions(out), (std::vector<std::string>{"MAPPO/1:train", "MAPPO/2:train",
                                                    "IPPO/1:train", "random/1:train"}));
  const json results = json::parse(read_file(out / "results.json"));
  ASSERT_EQ(results["labels"].size(), 3u);
  EXPECT_EQ(results["labels"][0]["label"], "MAPPO");
  EXPECT_EQ(results["labels"][0]["metrics"]["raw_return"]["seeds"], 2);
  EXPECT_EQ(results["labels"][2]["metrics"]["raw_return"]["n"], 8);  // its evaluation.episodes
  // Each label's results are its runs' eval.csv, pooled: MAPPO seed 1's own eval.json agrees.
  const json eval1 = json::parse(read_file(out / "runs/MAPPO/s1/summary.json"))["eval"];
  EXPECT_EQ(results["labels"][1]["metrics"]["raw_return"]["mean"],
            json::parse(read_file(
                out / "runs/IPPO/s1/summary.json"))["eval"]["metrics"]["raw_return"]["mean"]);
  EXPECT_GT(eval1["episodes"].get<int>(), 0);
  // Replays of each label's first seed, beside (not over) eval.csv.
  EXPECT_TRUE(fs::exists(out / "runs/MAPPO/s1/eval-replay-record.json"));
  EXPECT_FALSE(fs::exists(out / "runs/MAPPO/s2/eval-replay-record.json"));
  for (const char* f : {"results.md", "results.csv", "marl_eval.json", "report.html"})
    EXPECT_TRUE(fs::exists(out / f)) << f;
  EXPECT_NE(first.out.find("| MAPPO | 2 |"), std::string::npos) << first.out;
  EXPECT_NE(first.out.find("report: " + (out / "report.html").string()), std::string::npos);

  const auto metrics_time = fs::last_write_time(out / "runs/MAPPO/s1/metrics.csv");
  const std::string results_text = read_file(out / "results.json");
  auto second = compare(file, out.string());
  ASSERT_EQ(second.code, 0) << second.err;
  EXPECT_EQ(actions(out), (std::vector<std::string>{"MAPPO/1:reuse", "MAPPO/2:reuse",
                                                    "IPPO/1:reuse", "random/1:reuse"}));
  EXPECT_NE(second.out.find("0 to run"), std::string::npos) << second.out;
  EXPECT_EQ(fs::last_write_time(out / "runs/MAPPO/s1/metrics.csv"), metrics_time);
  EXPECT_EQ(read_file(out / "results.json"), results_text);  // a pure function of the runs
}

TEST_F(CompareCli, AnInterruptedRunIsResumedToTheNumbersOfAnUninterruptedOne) {
  const fs::path out = tmp_ / "out";
  const std::string dir = (out / "runs/MAPPO/s1").string();
  fs::create_directories(out / "runs/MAPPO");
  auto halted = marlflow({"train", pipeline("mappo_smoke.json"), "--seed", "1", "--out", dir,
                          "--checkpoint-every", "1", "--quiet", "--halt-after-episode", "2"});
  ASSERT_EQ(halted.code, 75) << halted.err;
  auto fresh = marlflow({"train", pipeline("mappo_smoke.json"), "--seed", "1", "--out",
                         (tmp_ / "fresh").string(), "--quiet"});
  ASSERT_EQ(fresh.code, 0) << fresh.err;
  json j = experiment();
  j["runs"].erase(1);
  j["runs"][0]["seeds"] = {1};
  j.erase("references");
  auto r = compare(write_experiment(j), out.string());
  ASSERT_EQ(r.code, 0) << r.err << r.out;
  EXPECT_EQ(actions(out), std::vector<std::string>{"MAPPO/1:resume"});
  EXPECT_EQ(read_file(fs::path(dir) / "metrics.csv"), read_file(tmp_ / "fresh/metrics.csv"));
  EXPECT_EQ(read_file(fs::path(dir) / "eval.csv"), read_file(tmp_ / "fresh/eval.csv"));
}

TEST_F(CompareCli, AChangedOverrideRetrainsOnlyThatRun) {
  json j = experiment();
  j["runs"].erase(0);  // IPPO seed 1 and the reference
  const fs::path out = tmp_ / "out";
  ASSERT_EQ(compare(write_experiment(j), out.string()).code, 0);
  j["runs"][0]["set"] = {"resources.env.params.envs=2"};
  auto r = compare(write_experiment(j), out.string());
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(actions(out), (std::vector<std::string>{"IPPO/1:retrain", "random/1:reuse"}));
  EXPECT_NE(r.out.find("retrain (pipeline hash"), std::string::npos) << r.out;
  const json run = json::parse(read_file(out / "runs/IPPO/s1/run.json"));
  EXPECT_EQ(run["sets"], json::array({"resources.env.params.envs=2"}));
}

TEST_F(CompareCli, BadExperimentsAreRefusedBeforeAnythingIsTrained) {
  json j = experiment();
  j["runs"][1]["label"] = "MAPPO";
  const std::string bad = write_experiment(j);
  auto r = compare(bad, (tmp_ / "out").string());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find(bad + ":/runs/1/label: label 'MAPPO' is used twice"), std::string::npos)
      << r.err;
  json k = experiment();
  k["runs"][1]["set"] = {"resources.env.params.agents=-1"};
  const std::string unloadable = write_experiment(k);
  auto u = compare(unloadable, (tmp_ / "out2").string());
  EXPECT_EQ(u.code, 1);
  EXPECT_NE(u.err.find(unloadable + ":/runs/1: label 'IPPO': the pipeline does not load"),
            std::string::npos)
      << u.err;
  EXPECT_NE(u.err.find("agents"), std::string::npos) << u.err;
  EXPECT_FALSE(fs::exists(tmp_ / "out2/runs"));  // nothing trained
}

}  // namespace

TEST_F(CompareCli, AGridIsOneLabelPerPointWithItsValuesAndSensitivityFigures) {
  const fs::path out = tmp_ / "sweep";
  auto r = marlflow(
      {"sweep", pipeline("mappo_smoke.json"), "--grid", "resources.actor.params.lr=0.001,0.003",
       "--grid", "resources.critic.params.lr=0.001,0.002", "--set", "resources.env.params.envs=2",
       "--seeds", "2", "--jobs", "2", "--out", out.string()});
  ASSERT_EQ(r.code, 0) << r.err << r.out;
  const json results = json::parse(read_file(out / "results.json"));
  ASSERT_EQ(results["labels"].size(), 4u);
  // The last key varies fastest; keys sharing "lr" are named actor.lr / critic.lr.
  EXPECT_EQ(results["labels"][1]["label"], "actor.lr-0.001_critic.lr-0.002");
  EXPECT_EQ(results["labels"][1]["grid"],
            (json{{"resources.actor.params.lr", 0.001}, {"resources.critic.params.lr", 0.002}}));
  EXPECT_EQ(results["labels"][3]["metrics"]["raw_return"]["seeds"], 2);
  const json run = json::parse(read_file(out / "runs/actor.lr-0.003_critic.lr-0.001/s2/run.json"));
  EXPECT_EQ(run["sets"],
            (json::array({"resources.env.params.envs=2", "resources.actor.params.lr=0.003",
                          "resources.critic.params.lr=0.001"})));
  for (const char* f : {"sensitivity_resources.actor.params.lr_raw_return.svg",
                        "sensitivity_resources.critic.params.lr_collision_rate.png"})
    EXPECT_TRUE(fs::exists(out / "figures" / f)) << f;
  auto bad =
      marlflow({"sweep", pipeline("mappo_smoke.json"), "--grid", "resources.actor.params.lr"});
  EXPECT_EQ(bad.code, 1);
  EXPECT_NE(bad.err.find("expected KEY=V1,V2"), std::string::npos) << bad.err;
}

// A build without MPI (the sanitizer presets) started as a rank of an mpirun job would be R
// copies of a serial compare writing the same folders: it refuses, saying why. (An MPI build is
// tested under the real mpirun in mpi_compare_test.)
TEST_F(CompareCli, StartsOneRunOfEveryLabelThenTheSlowestLabelsRunsFirst) {
  // "fast" (random policy on 8 envs, milliseconds) before "slow" (mappo_smoke, about a second)
  // in the file. On one job: one run of each label in file order, then the rest of the slow
  // label's before the rest of the fast one's. The order shows in the progress lines.
  json j = json::parse(R"({"format": "marlflow-experiment", "version": 1, "name": "order",
      "seeds": [1, 2, 3],
      "runs": [{"label": "fast", "pipeline": ")" +
                       pipeline("random.json") + R"(",
                "set": ["resources.env.params.envs=8", "evaluation.episodes=8"]},
               {"label": "slow", "pipeline": ")" +
                       pipeline("mappo_smoke.json") + R"("}]})");
  const std::string file = write_experiment(j);
  const auto r = marlflow({"compare", file, "--out", (tmp_ / "out").string(), "--jobs", "1",
                           "--no-figures", "--no-html"});
  ASSERT_EQ(r.code, 0) << r.err << r.out;
  std::vector<std::string> order;  // from the progress lines, "  [k/6] LABEL seed S: done in …"
  std::stringstream lines(r.out);
  for (std::string line; std::getline(lines, line);) {
    const size_t open = line.find("  ["), close = line.find("/6] "), colon = line.find(": done");
    if (open == 0 && close != std::string::npos && colon != std::string::npos)
      order.push_back(line.substr(close + 4, colon - close - 4));
  }
  const std::vector<std::string> expected = {"fast seed 1", "slow seed 1", "slow seed 2",
                                             "slow seed 3", "fast seed 2", "fast seed 3"};
  EXPECT_EQ(order, expected) << r.out;
  // The results are in file order whatever the order of the runs.
  const json results = json::parse(read_file(tmp_ / "out" / "results.json"));
  ASSERT_EQ(results["labels"].size(), 2u);
  EXPECT_EQ(results["labels"][0]["label"], "fast");
  EXPECT_EQ(results["labels"][1]["label"], "slow");
}

TEST_F(CompareCli, ABuildWithoutMpiRefusesToRunAsARankOfAnMpirunJob) {
  if (MF_BUILT_WITH_MPI) GTEST_SKIP() << "this build has MPI: mpi_compare_test covers mpirun";
  ::setenv("OMPI_COMM_WORLD_SIZE", "2", 1);  // what OpenMPI's mpirun sets in each rank
  auto r = marlflow({"compare", write_experiment(experiment()), "--out", (tmp_ / "out").string()});
  ::unsetenv("OMPI_COMM_WORLD_SIZE");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("error: this process was started by mpirun (OMPI_COMM_WORLD_SIZE is set), "
                       "but this marlflow was built without MPI"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(tmp_ / "out"));
}
