// `marlflow compare` spread over the ranks of an mpirun job (tools/dist, issue 15), as the real
// binary under the real mpirun with 2 ranks on this machine: the runs and results are those of a
// serial compare; a rank killed mid-run ends the job, named, and the next compare resumes every
// interrupted run to the numbers of an uninterrupted one; a rank that stops answering is named
// and ends the job after --rank-timeout; other commands refuse to run as several ranks.
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <thread>

#include "tests/tools/cli_process.h"
#include "tests/tools/mpi_job.h"

namespace {

namespace fs = std::filesystem;
using mf::testing::CliOutcome;
using mf::testing::read_file;
using nlohmann::json;

using mf::testing::mpirun;
using mf::testing::pipeline;

class MpiCompare : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    tmp_ = fs::temp_directory_path() /
           ("mf_mpi_compare_" + std::to_string(::getpid()) + "_" + info->name());
    fs::remove_all(tmp_);
    fs::create_directories(tmp_);
  }
  void TearDown() override { fs::remove_all(tmp_); }

  // MAPPO and IPPO smoke runs, seeds 1 and 2; `episodes` schedule episodes each.
  std::string experiment(int episodes) {
    const std::string e = std::to_string(episodes);
    json j = {{"format", "marlflow-experiment"},
              {"version", 1},
              {"name", "mpi"},
              {"seeds", {1, 2}},
              {"record", 0},
              {"runs", json::array()}};
    for (const char* algo : {"MAPPO", "IPPO"}) {
      const std::string file =
          std::string(algo) == "MAPPO" ? "mappo_smoke.json" : "ippo_smoke.json";
      j["runs"].push_back(
          {{"label", algo},
           {"pipeline", pipeline(file)},
           {"set", {"schedule.episodes=" + e, "resources.curriculum.params.episodes=" + e}}});
    }
    const fs::path f = tmp_ / "experiment.json";
    std::ofstream(f) << j.dump(2);
    return f.string();
  }
  std::vector<std::string> compare_args(const std::string& file, const std::string& out,
                                        std::vector<std::string> extra = {}) {
    std::vector<std::string> a = {"compare", file, "--out", out, "--no-figures", "--no-html"};
    a.insert(a.end(), extra.begin(), extra.end());
    return a;
  }
  fs::path scratch() { return tmp_ / ("cmd" + std::to_string(runs_++)); }
  // Starts `mpirun -np 2 marlflow compare ...`, returns its pid once rank 0 has printed rank 1's
  // pid (into *rank1), or -1 after 60 s.
  pid_t start_two_ranks(const std::vector<std::string>& args, const fs::path& s, pid_t* rank1) {
    const pid_t pid = mf::testing::spawn_marlflow(args, s, mpirun(2));
    const std::regex line("  rank 1: [^\n]*, pid ([0-9]+), ");
    for (int i = 0; i < 6000; ++i) {
      std::smatch m;
      const std::string out = read_file(s.string() + ".out");
      if (std::regex_search(out, m, line)) {
        *rank1 = static_cast<pid_t>(std::stol(m[1].str()));
        return pid;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return -1;
  }

  // Every run's training log and evaluation, byte for byte.
  static void expect_same_runs(const fs::path& a, const fs::path& b) {
    for (const char* run : {"MAPPO/s1", "MAPPO/s2", "IPPO/s1", "IPPO/s2"})
      for (const char* f : {"metrics.csv", "eval.csv"}) {
        const std::string x = read_file(a / "runs" / run / f);
        EXPECT_FALSE(x.empty()) << a / "runs" / run / f;
        EXPECT_EQ(x, read_file(b / "runs" / run / f)) << run << "/" << f;
      }
  }
  // results.json without what measures the machine (training seconds, env-steps/s) and the
  // run folders' paths.
  static json results_without_timing(const fs::path& out) {
    json r = json::parse(read_file(out / "results.json"));
    for (auto& label : r["labels"]) {
      label.erase("runs");
      label["metrics"].erase("train_s");
      label["metrics"].erase("env_steps_per_s");
    }
    return r;
  }

  fs::path tmp_;
  int runs_ = 0;
};

TEST_F(MpiCompare, TwoRanksTrainTheSerialRunsAndWriteTheSameResults) {
  const std::string file = experiment(6);
  CliOutcome serial =
      mf::testing::run_marlflow(compare_args(file, (tmp_ / "serial").string()), scratch());
  ASSERT_EQ(serial.code, 0) << serial.err << serial.out;
  CliOutcome ranks = mf::testing::run_marlflow(compare_args(file, (tmp_ / "ranks").string()),
                                               scratch(), mpirun(2));
  ASSERT_EQ(ranks.code, 0) << ranks.err << ranks.out;
  EXPECT_NE(ranks.out.find("4 to run, over 2 MPI ranks"), std::string::npos) << ranks.out;
  EXPECT_NE(ranks.out.find("  rank 1: "), std::string::npos) << ranks.out;
  expect_same_runs(tmp_ / "serial", tmp_ / "ranks");
  EXPECT_EQ(results_without_timing(tmp_ / "serial"), results_without_timing(tmp_ / "ranks"));
  // Dealt round-robin, and recorded.
  const json log = json::parse(read_file(tmp_ / "ranks/compare.json"));
  EXPECT_EQ(log["ranks"], 2);
  std::vector<int> dealt;
  for (const auto& r : log["runs"]) dealt.push_back(r["rank"].get<int>());
  EXPECT_EQ(dealt, (std::vector<int>{0, 1, 0, 1}));
  // A second distributed compare finds everything done.
  CliOutcome again = mf::testing::run_marlflow(compare_args(file, (tmp_ / "ranks").string()),
                                               scratch(), mpirun(2));
  ASSERT_EQ(again.code, 0) << again.err;
  EXPECT_NE(again.out.find("0 to run"), std::string::npos) << again.out;
}

TEST_F(MpiCompare, AKilledRankEndsTheJobNamedAndTheNextCompareResumesToTheSameNumbers) {
  const std::string file = experiment(600);
  CliOutcome serial =
      mf::testing::run_marlflow(compare_args(file, (tmp_ / "serial").string()), scratch());
  ASSERT_EQ(serial.code, 0) << serial.err << serial.out;
  const fs::path s = scratch();
  pid_t rank1 = -1;
  const pid_t job = start_two_ranks(compare_args(file, (tmp_ / "ranks").string()), s, &rank1);
  ASSERT_GT(job, 0) << read_file(s.string() + ".out") << read_file(s.string() + ".err");
  std::this_thread::sleep_for(std::chrono::milliseconds(700));  // into its first training
  ASSERT_EQ(::kill(rank1, SIGKILL), 0);
  CliOutcome killed = mf::testing::wait_marlflow(job, s);
  EXPECT_NE(killed.code, 0);
  EXPECT_TRUE(std::regex_search(killed.out + killed.err, std::regex("rank 1 .*exited on signal 9")))
      << killed.out << killed.err;
  // The next compare (on the ranks again) resumes or retrains what was cut short.
  CliOutcome resumed = mf::testing::run_marlflow(compare_args(file, (tmp_ / "ranks").string()),
                                                 scratch(), mpirun(2));
  ASSERT_EQ(resumed.code, 0) << resumed.err << resumed.out;
  // Rank 1's first run at least was cut short (rank 0's may have finished before the kill).
  EXPECT_TRUE(std::regex_search(resumed.out, std::regex(" [1-4] to run")))
      << "the kill came after every run had finished: " << resumed.out;
  expect_same_runs(tmp_ / "serial", tmp_ / "ranks");
  EXPECT_EQ(results_without_timing(tmp_ / "serial"), results_without_timing(tmp_ / "ranks"));
}

TEST_F(MpiCompare, ARankThatStopsAnsweringIsNamedAndEndsTheJob) {
  const std::string file = experiment(2000);
  const fs::path s = scratch();
  pid_t rank1 = -1;
  const pid_t job = start_two_ranks(
      compare_args(file, (tmp_ / "ranks").string(), {"--rank-timeout", "2"}), s, &rank1);
  ASSERT_GT(job, 0) << read_file(s.string() + ".out") << read_file(s.string() + ".err");
  ASSERT_EQ(::kill(rank1, SIGSTOP), 0);
  CliOutcome ended = mf::testing::wait_marlflow(job, s);
  ::kill(rank1, SIGKILL);  // in case mpirun left it stopped
  EXPECT_NE(ended.code, 0);
  EXPECT_NE(ended.err.find("error: rank 1 of 2 ("), std::string::npos) << ended.err;
  EXPECT_NE(ended.err.find("pid " + std::to_string(rank1) + ") has sent nothing for"),
            std::string::npos)
      << ended.err;
  EXPECT_NE(ended.err.find("--rank-timeout"), std::string::npos) << ended.err;
}

TEST_F(MpiCompare, OtherCommandsRefuseToRunAsSeveralRanks) {
  CliOutcome r = mf::testing::run_marlflow({"eval", (tmp_ / "run").string()}, scratch(), mpirun(2));
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("error: this command runs as one process, not as 2 MPI ranks"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(tmp_ / "run"));
  // One rank is one process: that works.
  CliOutcome one = mf::testing::run_marlflow(
      {"train", pipeline("mappo_smoke.json"), "--out", (tmp_ / "one").string(), "--quiet"},
      scratch(), mpirun(1));
  EXPECT_EQ(one.code, 0) << one.err;
  EXPECT_TRUE(fs::exists(tmp_ / "one/summary.json"));
}

}  // namespace
