// train::RunDirectory: opening (a missing directory, one without pipeline.json), the trained
// pipeline (final over initial), run.json, creation with and without --force semantics, and the
// checkpoints (latest, reading it, LATEST, retention).
#include "tools/train/run_dir.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "tools/train/checkpoint.h"

namespace mf::train {
namespace {

namespace fs = std::filesystem;

// A fresh directory per test, removed afterwards.
class RunDirTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() /
            ("mf_run_dir_" + std::to_string(::getpid()) + "_" +
             ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(root_);
    fs::create_directories(root_);
  }
  void TearDown() override { fs::remove_all(root_); }

  std::string dir(const std::string& name) const { return (root_ / name).string(); }
  static void write(const fs::path& p, const std::string& text) {
    fs::create_directories(p.parent_path());
    std::ofstream(p, std::ios::binary) << text;
  }
  static std::string read(const fs::path& p) {
    std::ifstream f(p, std::ios::binary);
    std::stringstream ss;
    ss << f.rdbuf();
    return ss.str();
  }
  // A directory with pipeline.json, as every run directory has from its start.
  RunDirectory opened(const std::string& name) {
    write(fs::path(dir(name)) / "pipeline.json", "{}\n");
    auto d = RunDirectory::open(dir(name));
    EXPECT_TRUE(d.ok()) << d.status().message();
    return std::move(d).value();
  }

  fs::path root_;
};

void expect_error(const Status& s, const std::string& part) {
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find(part), std::string::npos) << s.message();
}

TEST_F(RunDirTest, OpenRefusesAMissingDirectoryNamingIt) {
  auto d = RunDirectory::open(dir("nope"));
  expect_error(d.status(), "run directory '" + dir("nope") + "' does not exist");
  write(dir("file"), "x");
  expect_error(RunDirectory::open(dir("file")).status(),
               "'" + dir("file") + "' is not a directory");
}

TEST_F(RunDirTest, OpenRefusesADirectoryWithoutPipeline) {
  fs::create_directories(dir("empty"));
  write(fs::path(dir("empty")) / "notes.txt", "mine");
  expect_error(RunDirectory::open(dir("empty")).status(),
               "'" + dir("empty") + "' is not a marlflow train run directory (no pipeline.json)");
}

TEST_F(RunDirTest, TrainedPipelineIsTheFinalOneWhenPresent) {
  RunDirectory d = opened("run");
  EXPECT_EQ(d.path(), dir("run"));
  EXPECT_EQ(d.file(RunFile::kPipeline), dir("run") + "/pipeline.json");
  EXPECT_EQ(d.trained_pipeline_file(), d.file(RunFile::kPipeline));
  EXPECT_FALSE(d.has(RunFile::kFinalPipeline));
  ASSERT_TRUE(d.write_json(RunFile::kFinalPipeline, {{"pipeline", "after-swap"}}).ok());
  EXPECT_TRUE(d.has(RunFile::kFinalPipeline));
  EXPECT_EQ(d.trained_pipeline_file(), dir("run") + "/pipeline_final.json");
  EXPECT_EQ(read(d.file(RunFile::kFinalPipeline)), "{\n  \"pipeline\": \"after-swap\"\n}\n");
}

TEST_F(RunDirTest, EveryFileOfTheLayoutHasItsName) {
  RunDirectory d = opened("run");
  for (const auto& [f, name] : {std::pair{RunFile::kPipeline, "pipeline.json"},
                                {RunFile::kFinalPipeline, "pipeline_final.json"},
                                {RunFile::kRun, "run.json"},
                                {RunFile::kManifest, "manifest.json"},
                                {RunFile::kMetrics, "metrics.csv"},
                                {RunFile::kLosses, "losses.csv"},
                                {RunFile::kSummary, "summary.json"},
                                {RunFile::kEvalCsv, "eval.csv"},
                                {RunFile::kEvalJson, "eval.json"}}) {
    EXPECT_STREQ(RunDirectory::name(f), name);
    EXPECT_EQ(d.file(f), (fs::path(dir("run")) / name).string());
  }
  EXPECT_EQ(fs::path(RunDirectory::default_path("mappo", 3)).parent_path(), fs::path("runs"));
  EXPECT_EQ(fs::path(RunDirectory::default_path("mappo", 3)).filename().string().rfind("mappo-s3-"),
            0u);
}

TEST_F(RunDirTest, RunRecordIsCheckedForPresenceJsonAndVersion) {
  RunDirectory d = opened("run");
  expect_error(d.read_run().status(), "is not a marlflow train run directory (no run.json)");
  write(d.file(RunFile::kRun), "{not json");
  expect_error(d.read_run().status(), "'" + d.file(RunFile::kRun) + "' is not valid JSON");
  write(d.file(RunFile::kRun), "{\"version\": 7}");
  expect_error(d.read_run().status(), "has run format version 7, this marlflow writes version 1");
  write(d.file(RunFile::kRun), "{\"version\": 1, \"seed\": 4}");
  auto run = d.read_run();
  ASSERT_TRUE(run.ok()) << run.status().message();
  EXPECT_EQ(run.value()["seed"], 4);
}

TEST_F(RunDirTest, CreateRefusesANonEmptyDirectoryUnlessForcedAndKeepsForeignFiles) {
  auto fresh = RunDirectory::create(dir("new/run"), false, "h1");
  ASSERT_TRUE(fresh.ok()) << fresh.status().message();
  EXPECT_TRUE(fs::is_directory(dir("new/run") + "/checkpoints"));

  const fs::path run = dir("run");
  write(run / "pipeline.json", "{}");
  write(run / "eval.json", "{}");
  write(run / "losses.csv", "episode\n");
  write(run / "checkpoints" / "episode-000001.ckpt", "x");
  write(run / "notes.txt", "mine");
  expect_error(RunDirectory::create(run.string(), false, "h1").status(),
               "is not empty (it is not a marlflow train run); use --force to start over");
  write(run / "run.json", "{\"pipeline\": \"p\", \"pipeline_hash\": \"h1\"}");
  expect_error(RunDirectory::create(run.string(), false, "h1").status(),
               "it holds a run of this pipeline: continue it with --resume " + run.string());
  expect_error(RunDirectory::create(run.string(), false, "h2").status(),
               "it holds a run of another pipeline ('p')");
  write(root_ / "file", "x");
  expect_error(RunDirectory::create((root_ / "file").string(), true, "h1").status(),
               "exists and is not a directory");

  auto forced = RunDirectory::create(run.string(), true, "h2");
  ASSERT_TRUE(forced.ok()) << forced.status().message();
  EXPECT_EQ(read(run / "notes.txt"), "mine");  // only the layout's entries are removed
  for (const char* gone :
       {"pipeline.json", "run.json", "eval.json", "losses.csv", "checkpoints/episode-000001.ckpt"})
    EXPECT_FALSE(fs::exists(run / gone)) << gone;
  EXPECT_TRUE(fs::is_directory(run / "checkpoints"));
}

TEST_F(RunDirTest, LatestCheckpointIsWhatCommitNamedAndOnlyTheNewestTwoStay) {
  RunDirectory d = opened("run");
  expect_error(d.latest_checkpoint().status(),
               "'" + dir("run") + "' has no checkpoint (no " + dir("run") + "/checkpoints/LATEST)");
  expect_error(d.read_latest_checkpoint().status(), "has no checkpoint");
  EXPECT_EQ(d.checkpoint_path(42), dir("run") + "/checkpoints/episode-000042.ckpt");
  fs::create_directories(dir("run") + "/checkpoints");
  for (int64_t e : {2, 4, 6}) {
    StateDict s;
    s.ints["episode"] = e;
    ASSERT_TRUE(write_checkpoint(d.checkpoint_path(e), s).ok());
    ASSERT_TRUE(d.commit_checkpoint(d.checkpoint_path(e)).ok());
  }
  EXPECT_EQ(read(dir("run") + "/checkpoints/LATEST"), "episode-000006.ckpt\n");
  auto latest = d.latest_checkpoint();
  ASSERT_TRUE(latest.ok()) << latest.status().message();
  EXPECT_EQ(latest.value(), d.checkpoint_path(6));
  std::string path;
  auto state = d.read_latest_checkpoint(&path);
  ASSERT_TRUE(state.ok()) << state.status().message();
  EXPECT_EQ(path, d.checkpoint_path(6));
  EXPECT_EQ(state.value().ints.at("episode"), 6);
  EXPECT_FALSE(fs::exists(d.checkpoint_path(2)));  // retention: the two newest stay
  EXPECT_TRUE(fs::exists(d.checkpoint_path(4)));

  fs::remove(d.checkpoint_path(6));
  expect_error(d.latest_checkpoint().status(),
               "names " + d.checkpoint_path(6) + ", which is missing");
  write(dir("run") + "/checkpoints/LATEST", "../elsewhere.ckpt\n");
  expect_error(d.latest_checkpoint().status(), "does not name a checkpoint file");
}

// Row 8 / item 5 of issue 13: resume falls back along the checkpoint files, newest first; the
// commit of a fallback removes the stale newer files so the kept ones are it and its elder.
TEST_F(RunDirTest, CheckpointFilesAreNewestFirstAndACommitDropsNewerStaleOnes) {
  RunDirectory d = opened("run");
  EXPECT_TRUE(d.checkpoint_files().empty());  // no checkpoints/ at all
  ASSERT_TRUE(d.ensure_checkpoints_dir().ok());
  EXPECT_TRUE(fs::is_directory(dir("run") + "/checkpoints"));
  for (int64_t e : {9, 100, 10}) {
    StateDict s;
    s.ints["episode"] = e;
    ASSERT_TRUE(write_checkpoint(d.checkpoint_path(e), s).ok());
  }
  write(dir("run") + "/checkpoints/notes.txt", "mine");
  write(dir("run") + "/checkpoints/episode-x.ckpt", "not one of ours");
  EXPECT_EQ(d.checkpoint_files(),
            (std::vector<std::string>{d.checkpoint_path(100), d.checkpoint_path(10),
                                      d.checkpoint_path(9)}));
  EXPECT_EQ(RunDirectory::checkpoint_episode(d.checkpoint_path(42)), 42);
  EXPECT_EQ(RunDirectory::checkpoint_episode(dir("run") + "/checkpoints/LATEST"), -1);
  ASSERT_TRUE(d.commit_checkpoint(d.checkpoint_path(10)).ok());
  EXPECT_EQ(d.checkpoint_files(),
            (std::vector<std::string>{d.checkpoint_path(10), d.checkpoint_path(9)}));
  EXPECT_EQ(read(dir("run") + "/checkpoints/LATEST"), "episode-000010.ckpt\n");
  EXPECT_EQ(read(dir("run") + "/checkpoints/notes.txt"), "mine");
}

// Row 14 of issue 13: a kill during an atomic write leaves ".NAME.tmp.PID"; such files of a
// writer that is gone are removed, a running writer's are not, nor anything else.
TEST_F(RunDirTest, OrphanTempFilesOfKilledWritersAreRemovedAndLiveOnesKept) {
  RunDirectory d = opened("run");
  ASSERT_TRUE(d.ensure_checkpoints_dir().ok());
  const fs::path run = dir("run");
  const std::string gone = "2147483647";  // above any pid_max: no such process
  const fs::path orphans[] = {run / "checkpoints" / (".episode-000002.ckpt.tmp." + gone),
                              run / "checkpoints" / (".LATEST.tmp." + gone),
                              run / (".summary.json.tmp." + gone)};
  for (const fs::path& p : orphans) write(p, "partial");
  const fs::path live = run / ".eval.json.tmp.1";  // PID 1 is always running
  write(live, "being written");
  const fs::path mine[] = {run / "notes.tmp.5", run / ".hidden", run / ".x.tmp.12ab"};
  for (const fs::path& p : mine) write(p, "mine");
  std::vector<std::string> removed = d.remove_orphan_temp_files();
  std::sort(removed.begin(), removed.end());
  std::vector<std::string> expected;
  for (const fs::path& p : orphans) expected.push_back(p.string());
  std::sort(expected.begin(), expected.end());
  EXPECT_EQ(removed, expected);
  for (const fs::path& p : orphans) EXPECT_FALSE(fs::exists(p)) << p;
  EXPECT_TRUE(fs::exists(live));
  for (const fs::path& p : mine) EXPECT_TRUE(fs::exists(p)) << p;
  EXPECT_TRUE(d.remove_orphan_temp_files().empty());
}

}  // namespace
}  // namespace mf::train
