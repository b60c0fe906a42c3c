// `marlflow train` and `eval` as the real binary under faults (issue 13): the newest checkpoint
// missing, corrupt or holding NaN weights (resume falls back to the newest valid one, eval
// refuses), the checkpoints folder removed, an orphan temp file of a killed checkpoint write,
// SIGINT / SIGTERM (a checkpoint after the current episode, exit 128 + signal, resume exact) and
// a full disk under metrics.csv. Every resumed run must end with the uninterrupted run's
// metrics.csv, byte for byte.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <limits>
#include <string>
#include <thread>
#include <vector>

#include "tests/tools/cli_process.h"
#include "tests/tools/read_file.h"
#include "tools/train/checkpoint.h"

namespace {

namespace fs = std::filesystem;
using mf::testing::CliOutcome;
using mf::testing::read_file;
using mf::testing::spawn_marlflow;

std::string pipeline(const std::string& name) {
  return std::string(MF_SOURCE_DIR) + "/pipelines/" + name;
}

bool has(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

size_t lines(const std::string& text) {
  size_t n = 0;
  for (char c : text) n += c == '\n';
  return n;
}

// The temp files of atomic writes (".NAME.tmp.PID") anywhere in a run directory.
std::vector<std::string> temp_files(const fs::path& run) {
  std::vector<std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(run))
    if (e.path().filename().string().find(".tmp.") != std::string::npos)
      out.push_back(e.path().string());
  return out;
}

class TrainFaultCli : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    tmp_ = fs::temp_directory_path() /
           ("mf_train_fault_" + std::to_string(::getpid()) + "_" + info->name());
    fs::remove_all(tmp_);
    fs::create_directories(tmp_);
  }
  void TearDown() override { fs::remove_all(tmp_); }

  CliOutcome marlflow(const std::vector<std::string>& args) {
    return mf::testing::run_marlflow(args, tmp_ / ("run_" + std::to_string(runs_++)));
  }
  // The 4-episode MAPPO smoke run, without evaluation, with extra arguments.
  CliOutcome train(const std::string& out, const std::vector<std::string>& extra) {
    std::vector<std::string> a = {"train",    pipeline("mappo_smoke.json"), "--out", out, "--quiet",
                                  "--no-eval"};
    a.insert(a.end(), extra.begin(), extra.end());
    return marlflow(a);
  }
  // metrics.csv of the uninterrupted run (computed once per test).
  std::string full_metrics() {
    if (full_.empty()) {
      const std::string d = dir("full");
      CliOutcome r = train(d, {"--checkpoint-every", "1"});
      EXPECT_EQ(r.code, 0) << r.err;
      full_ = read_file(fs::path(d) / "metrics.csv");
    }
    return full_;
  }
  // A run halted after 3 of 4 episodes with a checkpoint after every one (1 and 2 kept... the
  // newest two: episode-000001 and episode-000002).
  fs::path halted(const std::string& name, const std::string& every = "1") {
    const std::string d = dir(name);
    CliOutcome r = train(d, {"--checkpoint-every", every, "--halt-after-episode", "3"});
    EXPECT_EQ(r.code, 75) << r.err;
    return d;
  }
  std::string dir(const std::string& name) const { return (tmp_ / name).string(); }

  fs::path tmp_;
  int runs_ = 0;
  std::string full_;
};

fs::path ckpt(const fs::path& run, int episode) {
  char b[32];
  std::snprintf(b, sizeof b, "episode-%06d.ckpt", episode);
  return run / "checkpoints" / b;
}

// Row 8 and item 5: the newest checkpoint missing or corrupt, an older one intact: resume says
// so, falls back to the older one (never to episode 0) and ends with the uninterrupted numbers.
TEST_F(TrainFaultCli, ResumeFallsBackPastAMissingOrCorruptNewestCheckpoint) {
  const std::string full = full_metrics();
  {
    const fs::path run = halted("deleted");
    fs::remove(ckpt(run, 2));
    CliOutcome r = marlflow({"train", "--resume", run.string(), "--quiet", "--no-eval"});
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_TRUE(has(r.err, "names " + ckpt(run, 2).string() + ", which is missing")) << r.err;
    EXPECT_TRUE(has(r.err, "falling back to " + ckpt(run, 1).string() + " (episode 1)")) << r.err;
    EXPECT_EQ(read_file(run / "metrics.csv"), full);
  }
  {
    const fs::path run = halted("corrupt");
    std::string bytes = read_file(ckpt(run, 2));
    ASSERT_GT(bytes.size(), 1000u);
    bytes[bytes.size() / 2] = static_cast<char>(bytes[bytes.size() / 2] ^ 0x04);
    std::ofstream(ckpt(run, 2), std::ios::binary | std::ios::trunc) << bytes;
    CliOutcome r = marlflow({"train", "--resume", run.string(), "--quiet", "--no-eval"});
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_TRUE(has(r.err, ckpt(run, 2).string() + "': checksum mismatch")) << r.err;
    EXPECT_TRUE(has(r.err, "falling back to " + ckpt(run, 1).string())) << r.err;
    EXPECT_EQ(read_file(run / "metrics.csv"), full);
    EXPECT_EQ(read_file(run / "checkpoints" / "LATEST"), "episode-000004.ckpt\n");
  }
  {
    // metrics.csv shorter than the newest checkpoint records (rows lost): the older checkpoint,
    // whose rows are all there, is the one resumed from; metrics.csv is not cut below it.
    const fs::path run = halted("short_csv");
    auto newest = mf::train::read_checkpoint(ckpt(run, 2).string());
    ASSERT_TRUE(newest.ok()) << newest.status().message();
    const int64_t bytes = newest.value().ints.at("run.metrics_csv_bytes");
    fs::resize_file(run / "metrics.csv", static_cast<uintmax_t>(bytes - 1));
    CliOutcome r = marlflow({"train", "--resume", run.string(), "--quiet", "--no-eval"});
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_TRUE(has(r.err, "is shorter than it records")) << r.err;
    EXPECT_TRUE(has(r.err, "falling back to " + ckpt(run, 1).string())) << r.err;
    EXPECT_EQ(read_file(run / "metrics.csv"), full);
  }
}

// Row 10: NaN weights in a checkpoint whose checksums are valid. `eval` refuses it naming the
// file and the tensor; resume falls back past it.
TEST_F(TrainFaultCli, NanWeightsInACheckpointAreRefusedByEvalAndSkippedByResume) {
  const std::string full = full_metrics();
  const fs::path run = halted("nan");
  auto state = mf::train::read_checkpoint(ckpt(run, 2).string());
  ASSERT_TRUE(state.ok()) << state.status().message();
  std::string poisoned;
  for (auto& [name, t] : state.value().tensors)
    if (name.rfind("resources.actor.", 0) == 0 && t.dtype() == mf::DType::kF32 && t.numel() > 3) {
      t.f32()[3] = std::numeric_limits<float>::quiet_NaN();
      poisoned = name;
      break;
    }
  ASSERT_FALSE(poisoned.empty());
  ASSERT_TRUE(mf::train::write_checkpoint(ckpt(run, 2).string(), state.value()).ok());

  CliOutcome ev = marlflow({"eval", run.string(), "--episodes", "2"});
  EXPECT_NE(ev.code, 0) << ev.out;
  EXPECT_TRUE(has(ev.err, ckpt(run, 2).string())) << ev.err;
  EXPECT_TRUE(has(ev.err, "tensor '" + poisoned + "' holds a non-finite value (nan at element 3)"))
      << ev.err;
  EXPECT_FALSE(fs::exists(run / "eval.csv"));

  CliOutcome r = marlflow({"train", "--resume", run.string(), "--quiet", "--no-eval"});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(has(r.err, "tensor '" + poisoned + "' holds a non-finite value")) << r.err;
  EXPECT_TRUE(has(r.err, "falling back to " + ckpt(run, 1).string())) << r.err;
  EXPECT_EQ(read_file(run / "metrics.csv"), full);
}

// Row 9: the checkpoints folder removed, then --resume: no state is left, so the run starts
// over from episode 0 (saying so), makes checkpoints/ again and ends with the uninterrupted
// numbers instead of cutting metrics.csv and failing on the first checkpoint write.
TEST_F(TrainFaultCli, ResumeWithoutTheCheckpointsFolderStartsOverAndEndsExact) {
  const std::string full = full_metrics();
  const fs::path run = halted("no_ckpts", "2");
  fs::remove_all(run / "checkpoints");
  CliOutcome r = marlflow(
      {"train", "--resume", run.string(), "--quiet", "--no-eval", "--checkpoint-every", "1"});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(has(r.err, "checkpoints/ was missing")) << r.err;
  EXPECT_EQ(read_file(run / "metrics.csv"), full);
  EXPECT_EQ(read_file(run / "checkpoints" / "LATEST"), "episode-000004.ckpt\n");
  // Every checkpoint refused: nothing to fall back to, so resume refuses (it does not start
  // over silently) naming the checkpoints.
  const fs::path bad = halted("all_bad");
  for (int e : {1, 2}) std::ofstream(ckpt(bad, e), std::ios::binary | std::ios::trunc) << "x";
  CliOutcome refused = marlflow({"train", "--resume", bad.string(), "--quiet", "--no-eval"});
  EXPECT_EQ(refused.code, 1);
  EXPECT_TRUE(has(refused.err, ckpt(bad, 1).string() + "': truncated")) << refused.err;
  EXPECT_TRUE(has(refused.err, "no usable checkpoint")) << refused.err;
}

// Row 14: a kill during a checkpoint write leaves ".episode-NNNNNN.ckpt.tmp.PID" (the writer's
// PID); the resume removes it, saying so, and nothing of the kind is left at the end.
TEST_F(TrainFaultCli, ResumeRemovesTheOrphanTempFileOfAKilledCheckpointWrite) {
  const fs::path run = halted("orphan");
  const fs::path orphan = run / "checkpoints" / ".episode-000003.ckpt.tmp.2147483647";
  std::ofstream(orphan, std::ios::binary) << "the first half of a checkpoint";
  const fs::path orphan2 = run / ".manifest.json.tmp.2147483647";
  std::ofstream(orphan2, std::ios::binary) << "{";
  CliOutcome r = marlflow({"train", "--resume", run.string(), "--quiet", "--no-eval"});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(has(r.err, "removed " + orphan.string())) << r.err;
  EXPECT_FALSE(fs::exists(orphan));
  EXPECT_FALSE(fs::exists(orphan2));
  EXPECT_TRUE(temp_files(run).empty());
}

// Row 16 (part): a full disk under metrics.csv (here /dev/full) says why the write failed.
TEST_F(TrainFaultCli, AFullDiskUnderMetricsCsvNamesTheReason) {
  ASSERT_TRUE(fs::exists("/dev/full"));
  const fs::path run = halted("full_disk", "2");
  fs::remove(run / "checkpoints" / "episode-000002.ckpt");
  fs::remove(run / "checkpoints" / "LATEST");
  fs::remove(run / "metrics.csv");
  fs::create_symlink("/dev/full", run / "metrics.csv");
  CliOutcome r = marlflow({"train", "--resume", run.string(), "--quiet", "--no-eval"});
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_TRUE(has(
      r.err, "failed writing '" + (run / "metrics.csv").string() + "': No space left on device"))
      << r.err;
}

// Row 13 and item 4: SIGINT / SIGTERM finish the current schedule episode, write its checkpoint
// (also off the --checkpoint-every boundary), exit with 128 + signal saying "interrupted", leave
// no temp file, and --resume ends with the numbers of an uninterrupted run.
TEST_F(TrainFaultCli, SigintAndSigtermCheckpointTheEpisodeAndResumeExactly) {
  const std::vector<std::string> common = {"train",
                                           pipeline("mappo_smoke.json"),
                                           "--set",
                                           "schedule.episodes=150",
                                           "--checkpoint-every",
                                           "1000",
                                           "--quiet",
                                           "--no-eval"};
  std::vector<std::string> a = common;
  a.insert(a.end(), {"--out", dir("full150")});
  CliOutcome full = marlflow(a);
  ASSERT_EQ(full.code, 0) << full.err;
  const std::string expected = read_file(fs::path(dir("full150")) / "metrics.csv");

  for (const int sig : {SIGINT, SIGTERM}) {
    const fs::path run = dir(std::string("sig") + std::to_string(sig));
    std::vector<std::string> b = common;
    b.insert(b.end(), {"--out", run.string()});
    const fs::path scratch = tmp_ / ("sig_" + std::to_string(sig));
    const pid_t pid = spawn_marlflow(b, scratch);
    // Signalled once the first episode's rows are in metrics.csv (the handler is set by then).
    const fs::path csv = run / "metrics.csv";
    const auto t0 = std::chrono::steady_clock::now();
    while (lines(read_file(csv)) < 2 &&
           std::chrono::steady_clock::now() - t0 < std::chrono::seconds(60))
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    ASSERT_GE(lines(read_file(csv)), 2u);
    ::kill(pid, sig);
    int status = 0;
    ::waitpid(pid, &status, 0);
    const std::string err = read_file(scratch.string() + ".err");
    ASSERT_TRUE(WIFEXITED(status)) << "killed by signal " << WTERMSIG(status) << ": " << err;
    EXPECT_EQ(WEXITSTATUS(status), 128 + sig) << err;
    EXPECT_TRUE(has(err, std::string("interrupted by ") + (sig == SIGINT ? "SIGINT" : "SIGTERM")))
        << err;
    EXPECT_TRUE(has(err, "marlflow train --resume " + run.string())) << err;
    EXPECT_FALSE(fs::exists(run / "summary.json"));
    EXPECT_TRUE(temp_files(run).empty());
    // The checkpoint covers every row written: the episode finished, nothing is redone.
    auto latest = mf::train::read_checkpoint(
        (run / "checkpoints" / read_file(run / "checkpoints" / "LATEST").substr(0, 19)).string());
    ASSERT_TRUE(latest.ok()) << latest.status().message();
    EXPECT_EQ(latest.value().ints.at("run.metrics_csv_bytes"),
              static_cast<int64_t>(fs::file_size(csv)));
    const int64_t at = latest.value().ints.at("session.next_episode");
    EXPECT_GE(at, 1);
    EXPECT_LT(at, 150);
    EXPECT_EQ(static_cast<int64_t>(lines(read_file(csv))), 1 + 8 * at);  // 8 envs per episode

    CliOutcome r = marlflow({"train", "--resume", run.string(), "--quiet", "--no-eval"});
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_EQ(read_file(csv), expected);
  }
}

// A signal during the final evaluation stops it at its next schedule episode (it used to run to
// the end and exit 0): exit 128 + signal naming the evaluation, no eval.csv or summary.json, no
// temp file, the final checkpoint kept; --resume then trains nothing more and finishes the run.
TEST_F(TrainFaultCli, SigintDuringTheFinalEvaluationStopsItAndResumeFinishesTheRun) {
  const fs::path run = dir("sig_eval");
  // 10^6 single-env evaluation episodes: minutes, unless the signal stops them.
  const std::vector<std::string> b = {
      "train",  pipeline("mappo_smoke.json"), "--set", "evaluation.episodes=1000000",
      "--set",  "evaluation.max_envs=1",      "--out", run.string(),
      "--quiet"};
  const fs::path scratch = tmp_ / "sig_eval";
  const pid_t pid = spawn_marlflow(b, scratch);
  // Training is over once metrics.csv has all 4 x 8 rows and the last checkpoint is committed;
  // then the evaluation runtime is built and runs.
  const fs::path csv = run / "metrics.csv";
  const fs::path last = run / "checkpoints" / "LATEST";
  const auto t0 = std::chrono::steady_clock::now();
  auto trained = [&] {
    return lines(read_file(csv)) == 33u && fs::exists(last) &&
           has(read_file(last), "episode-000004.ckpt");
  };
  while (!trained() && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(120))
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  ASSERT_TRUE(trained()) << read_file(last);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // into the evaluation
  ::kill(pid, SIGINT);
  // Bounded: a signal the evaluation ignores would keep it running for minutes.
  int status = 0;
  const auto t1 = std::chrono::steady_clock::now();
  while (::waitpid(pid, &status, WNOHANG) == 0) {
    if (std::chrono::steady_clock::now() - t1 > std::chrono::seconds(60)) {
      ::kill(pid, SIGKILL);
      ::waitpid(pid, &status, 0);
      FAIL() << "the evaluation went on 60 s after SIGINT";
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  const std::string err = read_file(scratch.string() + ".err");
  ASSERT_TRUE(WIFEXITED(status)) << "killed by signal " << WTERMSIG(status) << ": " << err;
  EXPECT_EQ(WEXITSTATUS(status), 128 + SIGINT) << err;
  EXPECT_TRUE(has(err, "interrupted by SIGINT during the final evaluation")) << err;
  EXPECT_TRUE(has(err, "marlflow train --resume " + run.string())) << err;
  EXPECT_FALSE(fs::exists(run / "summary.json"));
  EXPECT_FALSE(fs::exists(run / "eval.csv"));
  EXPECT_TRUE(temp_files(run).empty());
  const std::string rows = read_file(csv);

  // Resume: nothing left to train; the run is finished (here without the long evaluation).
  CliOutcome r = marlflow({"train", "--resume", run.string(), "--quiet", "--no-eval"});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(read_file(csv), rows);
  EXPECT_TRUE(fs::exists(run / "summary.json"));
}

// A Linux file name is any bytes, JSON only UTF-8: a pipeline file and a run directory whose
// names are not UTF-8 used to abort train (an uncaught exception writing run.json). The run
// works, resumes, and records the names with U+FFFD for the invalid byte.
TEST_F(TrainFaultCli, APipelineAndARunDirectoryWhoseNamesAreNotUtf8Work) {
  const fs::path odd = tmp_ / "odd\xff";
  fs::create_directories(odd);
  std::string text = read_file(pipeline("mappo_smoke.json"));
  const std::string from = "\"extends\": \"mappo.json\"";
  const size_t at = text.find(from);
  ASSERT_NE(at, std::string::npos) << text;
  text.replace(at, from.size(), "\"extends\": \"" + pipeline("mappo.json") + "\"");
  std::ofstream(odd / "p.json") << text;
  const fs::path run = odd / "run\xfe";
  CliOutcome r = marlflow({"train", (odd / "p.json").string(), "--out", run.string(), "--quiet",
                           "--no-eval", "--checkpoint-every", "1", "--halt-after-episode", "2"});
  ASSERT_EQ(r.code, 75) << r.err;  // halted after episode 2: resumed below
  const std::string recorded = read_file(run / "run.json");
  EXPECT_NE(recorded.find("odd\xef\xbf\xbd/p.json"), std::string::npos) << recorded;  // U+FFFD
  r = marlflow({"train", "--resume", run.string(), "--quiet", "--no-eval"});
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(fs::exists(run / "summary.json"));
}

}  // namespace
