// Data-parallel `marlflow train` (issue 15 item 1) as the real binary under the real mpirun with
// 2 ranks on this machine: the run directory of 2 ranks is that of one process with the same
// update blocks (metrics.csv, losses.csv and eval.csv byte for byte, every checkpoint's state but
// its wall-clock seconds); a run resumes with another rank count, including 1, to the same
// bytes; a killed rank ends the job, named by mpirun, and the run resumes to the same bytes.
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <bit>
#include <chrono>
#include <filesystem>
#include <regex>
#include <string>
#include <thread>
#include <vector>

#include "tests/tools/cli_process.h"
#include "tests/tools/mpi_job.h"
#include "tools/train/checkpoint.h"

namespace {

namespace fs = std::filesystem;
using mf::testing::CliOutcome;
using mf::testing::read_file;

using mf::testing::mpirun;
using mf::testing::pipeline;

class MpiTrain : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    tmp_ = fs::temp_directory_path() /
           ("mf_mpi_train_" + std::to_string(::getpid()) + "_" + info->name());
    fs::remove_all(tmp_);
    fs::create_directories(tmp_);
  }
  void TearDown() override { fs::remove_all(tmp_); }

  fs::path scratch() { return tmp_ / ("cmd" + std::to_string(runs_++)); }

  // `marlflow train FILE` into tmp_/out with update blocks `blocks`, one thread per process,
  // `episodes` schedule episodes, a checkpoint after every one.
  std::vector<std::string> train_args(const std::string& file, const std::string& out, int blocks,
                                      int episodes, std::vector<std::string> extra = {"--quiet"}) {
    const std::string b = std::to_string(blocks), e = std::to_string(episodes);
    std::vector<std::string> a = {"train",
                                  pipeline(file),
                                  "--out",
                                  (tmp_ / out).string(),
                                  "--threads",
                                  "1",
                                  "--checkpoint-every",
                                  "1",
                                  "--set",
                                  "resources.actor.params.update_blocks=" + b,
                                  "--set",
                                  "resources.critic.params.update_blocks=" + b,
                                  "--set",
                                  "schedule.episodes=" + e,
                                  "--set",
                                  "resources.curriculum.params.episodes=" + e};
    a.insert(a.end(), extra.begin(), extra.end());
    return a;
  }

  // The run directories' training log, losses and evaluation, byte for byte, and their
  // newest checkpoints' state but the wall-clock seconds.
  void expect_same_run(const std::string& a, const std::string& b) {
    for (const char* f : {"metrics.csv", "losses.csv", "eval.csv"}) {
      const std::string x = read_file(tmp_ / a / f);
      EXPECT_FALSE(x.empty()) << tmp_ / a / f;
      EXPECT_EQ(x, read_file(tmp_ / b / f)) << f;
    }
    const std::string latest = read_file(tmp_ / a / "checkpoints/LATEST");
    ASSERT_FALSE(latest.empty());
    const std::string name = fs::path(latest.substr(0, latest.find('\n'))).filename().string();
    auto x = mf::train::read_checkpoint((tmp_ / a / "checkpoints" / name).string());
    auto y = mf::train::read_checkpoint((tmp_ / b / "checkpoints" / name).string());
    ASSERT_TRUE(x.ok()) << x.status().message();
    ASSERT_TRUE(y.ok()) << y.status().message();
    ASSERT_EQ(x.value().tensors.size(), y.value().tensors.size());
    for (const auto& [k, t] : x.value().tensors) {
      ASSERT_TRUE(y.value().tensors.count(k)) << k;
      EXPECT_TRUE(t.bitwise_equal(y.value().tensors.at(k))) << k;
    }
    EXPECT_EQ(x.value().ints, y.value().ints);
    EXPECT_EQ(x.value().strings, y.value().strings);
    for (const auto& [k, v] : x.value().scalars) {
      if (k == "run.wall_seconds" || k == "session.train_seconds") continue;  // the machine's
      EXPECT_EQ(std::bit_cast<uint64_t>(v), std::bit_cast<uint64_t>(y.value().scalars.at(k))) << k;
    }
  }

  fs::path tmp_;
  int runs_ = 0;
};

TEST_F(MpiTrain, TwoRanksOfMappoSmokeWriteTheRunOfOneProcess) {
  CliOutcome one =
      mf::testing::run_marlflow(train_args("mappo_smoke.json", "one", 2, 4), scratch());
  ASSERT_EQ(one.code, 0) << one.err;
  CliOutcome two = mf::testing::run_marlflow(train_args("mappo_smoke.json", "two", 2, 4, {}),
                                             scratch(), mpirun(2));
  ASSERT_EQ(two.code, 0) << two.err;
  EXPECT_NE(two.err.find("data-parallel training over 2 MPI ranks"), std::string::npos) << two.err;
  expect_same_run("one", "two");
  const std::string summary = read_file(tmp_ / "two/summary.json");
  EXPECT_NE(summary.find("\"ranks\": 2"), std::string::npos) << summary;
  // The job's counters: every env's steps, not rank 0's.
  EXPECT_NE(summary.find("\"env_steps\": 800"), std::string::npos) << summary;
}

TEST_F(MpiTrain, TwoRanksOfIppoSmokeWriteTheRunOfOneProcess) {
  CliOutcome one = mf::testing::run_marlflow(train_args("ippo_smoke.json", "one", 4, 4), scratch());
  ASSERT_EQ(one.code, 0) << one.err;
  CliOutcome two =
      mf::testing::run_marlflow(train_args("ippo_smoke.json", "two", 4, 4), scratch(), mpirun(2));
  ASSERT_EQ(two.code, 0) << two.err;
  expect_same_run("one", "two");
}

TEST_F(MpiTrain, ARunResumesWithAnotherRankCountToTheSameBytes) {
  CliOutcome whole =
      mf::testing::run_marlflow(train_args("mappo_smoke.json", "whole", 2, 6), scratch());
  ASSERT_EQ(whole.code, 0) << whole.err;
  // 2 ranks halted after episode 3, resumed by one process.
  CliOutcome half = mf::testing::run_marlflow(
      train_args("mappo_smoke.json", "a", 2, 6, {"--quiet", "--halt-after-episode", "3"}),
      scratch(), mpirun(2));
  ASSERT_NE(half.code, 0);
  ASSERT_TRUE(fs::exists(tmp_ / "a/checkpoints/episode-000002.ckpt")) << half.err;
  CliOutcome rest =
      mf::testing::run_marlflow({"train", "--resume", (tmp_ / "a").string(), "--quiet"}, scratch());
  ASSERT_EQ(rest.code, 0) << rest.err;
  expect_same_run("whole", "a");
  // One process halted, resumed by 2 ranks.
  CliOutcome first = mf::testing::run_marlflow(
      train_args("mappo_smoke.json", "b", 2, 6, {"--quiet", "--halt-after-episode", "2"}),
      scratch());
  ASSERT_NE(first.code, 0);
  CliOutcome ranks = mf::testing::run_marlflow(
      {"train", "--resume", (tmp_ / "b").string(), "--quiet"}, scratch(), mpirun(2));
  ASSERT_EQ(ranks.code, 0) << ranks.err;
  expect_same_run("whole", "b");
}

TEST_F(MpiTrain, AKilledRankEndsTheJobNamedAndTheRunResumesToTheSameBytes) {
  constexpr int kEpisodes = 300;
  CliOutcome whole =
      mf::testing::run_marlflow(train_args("mappo_smoke.json", "whole", 2, kEpisodes), scratch());
  ASSERT_EQ(whole.code, 0) << whole.err;
  const fs::path s = scratch();
  const pid_t job = mf::testing::spawn_marlflow(
      train_args("mappo_smoke.json", "killed", 2, kEpisodes, {}), s, mpirun(2));
  // Rank 0 names rank 1's pid first thing.
  const std::regex line("  rank 1: [^\n]*, pid ([0-9]+)\n");  // the whole line: every digit
  pid_t rank1 = -1;
  for (int i = 0; i < 6000 && rank1 < 0; ++i) {
    std::smatch m;
    const std::string err = read_file(s.string() + ".err");
    if (std::regex_search(err, m, line)) rank1 = static_cast<pid_t>(std::stol(m[1].str()));
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_GT(rank1, 0) << read_file(s.string() + ".err");
  // Into the training: LATEST past episode 3 (polling for one checkpoint file could miss it:
  // only the newest two are kept).
  const std::regex latest_episode("episode-([0-9]+)\\.ckpt");
  auto past_episode_3 = [&] {
    std::smatch m;
    const std::string latest = read_file(tmp_ / "killed/checkpoints/LATEST");
    return std::regex_search(latest, m, latest_episode) && std::stol(m[1].str()) >= 3;
  };
  for (int i = 0; i < 6000 && !past_episode_3(); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  ASSERT_EQ(::kill(rank1, SIGKILL), 0);
  CliOutcome killed = mf::testing::wait_marlflow(job, s);
  EXPECT_NE(killed.code, 0);
  EXPECT_TRUE(std::regex_search(killed.out + killed.err, std::regex("rank 1 .*exited on signal 9")))
      << killed.out << killed.err;
  EXPECT_FALSE(fs::exists(tmp_ / "killed/summary.json")) << "the kill came after the end";
  CliOutcome resumed = mf::testing::run_marlflow(
      {"train", "--resume", (tmp_ / "killed").string(), "--quiet"}, scratch(), mpirun(2));
  ASSERT_EQ(resumed.code, 0) << resumed.err;
  expect_same_run("whole", "killed");
}

TEST_F(MpiTrain, APipelineOfAnotherPluginIsRefusedNamingIt) {
  CliOutcome r = mf::testing::run_marlflow(
      {"train", pipeline("qmix_smoke.json"), "--out", (tmp_ / "q").string(), "--quiet"}, scratch(),
      mpirun(2));
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("uses plugin 'qmix', which data-parallel training"), std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(tmp_ / "q"));
}

}  // namespace
