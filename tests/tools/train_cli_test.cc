// `marlflow train` as the real binary on the smoke pipelines, in temporary directories:
// metrics.csv identical with 1 and 2 threads, halt/SIGKILL and resume end with the numbers of an
// uninterrupted run (metrics.csv and losses.csv), the run directory's contents, losses.csv's
// columns and rows, --swap-at (IPPO -> MAPPO), and refusals.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

#include "operators/metrics/episode_metrics.h"
#include "tools/train/checkpoint.h"

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

const std::string kBin = MF_MARLFLOW_BIN;

std::string pipeline(const std::string& name) {
  return std::string(MF_SOURCE_DIR) + "/pipelines/" + name;
}

std::string read_all(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

json read_json(const fs::path& p) {
  return json::parse(read_all(p));
}

struct Outcome {
  int code = -1;
  std::string err;  // stderr
};

pid_t spawn(const std::vector<std::string>& args, const fs::path& err_file) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    int fd = ::open(err_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    int null = ::open("/dev/null", O_WRONLY);
    if (fd >= 0) ::dup2(fd, 2);
    if (null >= 0) ::dup2(null, 1);
    std::vector<char*> argv;
    argv.push_back(const_cast<char*>(kBin.c_str()));
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    ::setenv("MARLFLOW_PLUGIN_PATH", MF_ALGO_PLUGIN_DIR, 1);
    ::execv(kBin.c_str(), argv.data());
    ::_exit(127);
  }
  return pid;
}

int wait_code(pid_t pid) {
  int status = 0;
  ::waitpid(pid, &status, 0);
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  return 128 + WTERMSIG(status);
}

class TrainCli : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    tmp_ = fs::temp_directory_path() /
           ("mf_train_cli_" + std::to_string(::getpid()) + "_" + info->name());
    fs::remove_all(tmp_);
    fs::create_directories(tmp_);
  }
  void TearDown() override { fs::remove_all(tmp_); }

  Outcome train(const std::vector<std::string>& args) {
    std::vector<std::string> a = {"train"};
    a.insert(a.end(), args.begin(), args.end());
    const fs::path err = tmp_ / ("stderr_" + std::to_string(runs_++) + ".txt");
    Outcome r;
    r.code = wait_code(spawn(a, err));
    r.err = read_all(err);
    return r;
  }
  std::string dir(const std::string& name) const { return (tmp_ / name).string(); }
  void expect_kill_then_resume_exact(const std::string& file, const std::string& episodes);

  fs::path tmp_;
  int runs_ = 0;
};

TEST_F(TrainCli, MetricsCsvIsIdenticalWithOneAndTwoThreads) {
  for (const char* p : {"mappo_smoke.json", "ippo_smoke.json"}) {
    const std::string a = dir(std::string(p) + "_t1"), b = dir(std::string(p) + "_t2");
    Outcome ra = train({pipeline(p), "--threads", "1", "--out", a, "--quiet"});
    Outcome rb = train({pipeline(p), "--threads", "2", "--out", b, "--quiet"});
    ASSERT_EQ(ra.code, 0) << ra.err;
    ASSERT_EQ(rb.code, 0) << rb.err;
    const std::string ca = read_all(fs::path(a) / "metrics.csv");
    EXPECT_GT(ca.size(), 100u);
    EXPECT_EQ(ca, read_all(fs::path(b) / "metrics.csv")) << p;
    EXPECT_EQ(read_all(fs::path(a) / "eval.csv"), read_all(fs::path(b) / "eval.csv")) << p;
    const json sa = read_json(fs::path(a) / "summary.json");
    const json sb = read_json(fs::path(b) / "summary.json");
    EXPECT_EQ(sa["eval"]["metrics"], sb["eval"]["metrics"]) << p;
    EXPECT_EQ(sa["threads"], 1);
    EXPECT_EQ(sb["threads"], 2);
  }
}

TEST_F(TrainCli, HaltAndResumeEndWithTheNumbersOfAnUninterruptedRun) {
  const std::string full = dir("full"), cut = dir("cut");
  Outcome r =
      train({pipeline("mappo_smoke.json"), "--out", full, "--checkpoint-every", "2", "--quiet"});
  ASSERT_EQ(r.code, 0) << r.err;
  // Halted after episode 3: not on a checkpoint boundary (the checkpoint is at 2).
  Outcome h = train({pipeline("mappo_smoke.json"), "--out", cut, "--checkpoint-every", "2",
                     "--threads", "2", "--quiet", "--halt-after-episode", "3"});
  EXPECT_EQ(h.code, 75) << h.err;
  EXPECT_FALSE(fs::exists(fs::path(cut) / "summary.json"));
  EXPECT_EQ(read_all(fs::path(cut) / "checkpoints" / "LATEST"), "episode-000002.ckpt\n");
  Outcome res = train({"--resume", cut, "--threads", "1", "--quiet"});
  ASSERT_EQ(res.code, 0) << res.err;
  EXPECT_EQ(read_all(fs::path(full) / "metrics.csv"), read_all(fs::path(cut) / "metrics.csv"));
  // losses.csv: the row of episode 3 written before the halt is cut back to the checkpoint's
  // length, and written again.
  const std::string losses = read_all(fs::path(full) / "losses.csv");
  EXPECT_NE(losses.find("\n3,"), std::string::npos) << losses;
  EXPECT_EQ(losses, read_all(fs::path(cut) / "losses.csv"));
  const json a = read_json(fs::path(full) / "summary.json");
  const json b = read_json(fs::path(cut) / "summary.json");
  EXPECT_EQ(a["eval"]["metrics"], b["eval"]["metrics"]);
  for (const char* k : {"env_steps", "agent_steps", "gradient_steps", "episodes"})
    EXPECT_EQ(a[k], b[k]) << k;
  EXPECT_EQ(read_all(fs::path(full) / "eval.csv"), read_all(fs::path(cut) / "eval.csv"));
}

// SIGKILL once the first checkpoint exists, then --resume: the run ends with the numbers of an
// uninterrupted one (metrics.csv byte for byte, the summary's counters), keeping two checkpoints.
void TrainCli::expect_kill_then_resume_exact(const std::string& file, const std::string& episodes) {
  const std::vector<std::string> common = {
      pipeline(file), "--set",    "schedule.episodes=" + episodes, "--checkpoint-every", "5",
      "--quiet",      "--no-eval"};
  const std::string full = dir(file + "-full"), killed = dir(file + "-killed");
  std::vector<std::string> a = common;
  a.insert(a.end(), {"--out", full});
  Outcome r = train(a);
  ASSERT_EQ(r.code, 0) << r.err;

  std::vector<std::string> b = {"train"};
  b.insert(b.end(), common.begin(), common.end());
  b.insert(b.end(), {"--out", killed});
  const pid_t pid = spawn(b, tmp_ / "killed_stderr.txt");
  const fs::path latest = fs::path(killed) / "checkpoints" / "LATEST";
  const auto t0 = std::chrono::steady_clock::now();
  while (!fs::exists(latest) && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(60))
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  ASSERT_TRUE(fs::exists(latest));
  ::kill(pid, SIGKILL);
  EXPECT_EQ(wait_code(pid), 128 + SIGKILL);
  EXPECT_FALSE(fs::exists(fs::path(killed) / "summary.json"));  // killed mid-run

  Outcome res = train({"--resume", killed, "--quiet"});
  ASSERT_EQ(res.code, 0) << res.err;
  EXPECT_EQ(read_all(fs::path(full) / "metrics.csv"), read_all(fs::path(killed) / "metrics.csv"));
  const std::string losses = read_all(fs::path(full) / "losses.csv");
  EXPECT_EQ(std::count(losses.begin(), losses.end(), '\n'), 1 + std::stoll(episodes));
  EXPECT_EQ(losses, read_all(fs::path(killed) / "losses.csv"));
  const json sa = read_json(fs::path(full) / "summary.json");
  const json sb = read_json(fs::path(killed) / "summary.json");
  for (const char* k : {"env_steps", "agent_steps", "gradient_steps", "episodes"})
    EXPECT_EQ(sa[k], sb[k]) << k;
  // Only the last two checkpoints (+ LATEST) are kept.
  int ckpts = 0;
  for (const auto& e : fs::directory_iterator(fs::path(killed) / "checkpoints"))
    ckpts += e.path().extension() == ".ckpt";
  EXPECT_EQ(ckpts, 2);
}

TEST_F(TrainCli, SigkillThenResumeEndsWithTheNumbersOfAnUninterruptedRun) {
  expect_kill_then_resume_exact("mappo_smoke.json", "120");
}

// QMIX: the replay (committed episodes, head, size) and the learner come back from the
// checkpoint, and the batches are keyed by the schedule position, so nothing differs.
TEST_F(TrainCli, QmixSigkillThenResumeEndsWithTheNumbersOfAnUninterruptedRun) {
  expect_kill_then_resume_exact("qmix_smoke.json", "40");
}

std::vector<std::string> split(const std::string& line, char sep) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  std::string x;
  while (std::getline(ss, x, sep)) out.push_back(x);
  return out;
}

TEST_F(TrainCli, RunDirectoryHoldsEveryFileColumnAndCounter) {
  const std::string out = dir("run");
  Outcome r = train({pipeline("mappo_smoke.json"), "--out", out, "--quiet"});
  ASSERT_EQ(r.code, 0) << r.err;
  const fs::path d(out);
  for (const char* f : {"pipeline.json", "run.json", "manifest.json", "metrics.csv", "losses.csv",
                        "summary.json", "eval.csv", "checkpoints/LATEST"})
    EXPECT_TRUE(fs::exists(d / f)) << f;
  EXPECT_FALSE(fs::exists(d / "pipeline_final.json"));
  // Always a checkpoint after the last episode.
  EXPECT_EQ(read_all(d / "checkpoints" / "LATEST"), "episode-000004.ckpt\n");

  const json p = read_json(d / "pipeline.json");
  const json& res = p.at("resources");
  const int64_t envs = res["env"]["params"]["envs"], steps = res["env"]["params"]["max_cycles"];
  const int64_t agents = res["env"]["params"]["agents"];
  const int64_t episodes = p["schedule"]["episodes"];
  auto updates = [&](const char* who) {
    return res[who]["params"]["epochs"].get<int64_t>() *
           res[who]["params"]["minibatches"].get<int64_t>();
  };

  // metrics.csv: every metric of metrics.md plus the curriculum values, one row per episode.
  std::ifstream csv(d / "metrics.csv");
  std::string header, line;
  std::getline(csv, header);
  const std::vector<std::string> cols = split(header, ',');
  const std::set<std::string> colset(cols.begin(), cols.end());
  EXPECT_EQ(cols.at(0), "episode");
  EXPECT_EQ(cols.at(1), "env");
  for (mf::metrics::Metric m : mf::metrics::all_metrics())
    EXPECT_TRUE(colset.count(std::string(mf::metrics::metric_name(m)))) << metric_name(m);
  for (const auto& [k, v] : res["curriculum"]["params"].items())
    if (v.is_array()) {
      EXPECT_TRUE(colset.count(k)) << "curriculum value " << k;
    }
  int64_t rows = 0;
  std::string last;
  while (std::getline(csv, line)) {
    EXPECT_EQ(split(line, ',').size(), cols.size());
    ++rows;
    last = line;
  }
  EXPECT_EQ(rows, envs * episodes);
  EXPECT_EQ(split(last, ',').at(0), std::to_string(episodes - 1));

  const json s = read_json(d / "summary.json");
  for (const char* k : {"pipeline", "pipeline_hash", "seed", "threads", "episodes", "env_steps",
                        "agent_steps", "gradient_steps", "wall_s", "train_s", "env_steps_per_s",
                        "peak_rss_mb", "eval", "train_tail"})
    EXPECT_TRUE(s.contains(k)) << k;
  EXPECT_EQ(s["pipeline"], p["pipeline"]);
  EXPECT_EQ(s["env_steps"].get<int64_t>(), envs * episodes * steps);
  EXPECT_EQ(s["agent_steps"].get<int64_t>(), agents * envs * episodes * steps);
  EXPECT_EQ(s["episodes"].get<int64_t>(), envs * episodes);
  EXPECT_EQ(s["gradient_steps"].get<int64_t>(), episodes * (updates("actor") + updates("critic")));
  EXPECT_GT(s["env_steps_per_s"].get<double>(), 0.0);
  EXPECT_GT(s["peak_rss_mb"].get<double>(), 1.0);
  EXPECT_GE(s["wall_s"].get<double>(), s["train_s"].get<double>());
  EXPECT_EQ(s["pipeline_hash"].get<std::string>().size(), 16u);
  for (mf::metrics::Metric m : mf::metrics::all_metrics()) {
    const json& e = s["eval"]["metrics"][std::string(mf::metrics::metric_name(m))];
    EXPECT_TRUE(e.contains("mean") && e.contains("std") && e.contains("n")) << metric_name(m);
    EXPECT_GT(e["n"].get<int64_t>(), 0);
  }
  const json m = read_json(d / "manifest.json");
  for (const char* k : {"marlflow_revision", "dirty", "compiler", "compiler_version", "cxx_flags",
                        "build_type", "cpu_model", "threads", "hostname"})
    EXPECT_TRUE(m.contains(k)) << k;
  const json run = read_json(d / "run.json");
  for (const char* k :
       {"version", "file", "seed", "threads", "sets", "swap_at", "checkpoint_every"})
    EXPECT_TRUE(run.contains(k)) << k;
}

TEST_F(TrainCli, SwapAtKeepsTheActorRebuildsTheCriticAndResumesAcrossTheSwap) {
  const std::string full = dir("full"), cut = dir("cut");
  Outcome r =
      train({pipeline("ippo_smoke.json"), "--out", full, "--swap-at", "2=mappo", "--quiet"});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("resource 'actor': ippo.actor -> mappo.actor: kept (state carried)"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("resource 'critic': ippo.critic -> mappo.critic: rebuilt (inputs differ)"),
            std::string::npos)
      << r.err;
  const std::string final_text = read_all(fs::path(full) / "pipeline_final.json");
  EXPECT_EQ(final_text.find("\"ippo."), std::string::npos);
  EXPECT_NE(final_text.find("\"mappo.actor\""), std::string::npos);
  EXPECT_NE(final_text.find("\"mappo.update_critic\""), std::string::npos);
  EXPECT_EQ(read_json(fs::path(full) / "run.json")["swap_at"][0]["plugin"], "mappo");

  // Halted after the swap (episode 3, checkpoint at 2 taken before the swap): the resume creates
  // IPPO, performs the swap still ahead, and ends where the uninterrupted swapped run did.
  Outcome h = train({pipeline("ippo_smoke.json"), "--out", cut, "--swap-at", "2=mappo",
                     "--checkpoint-every", "2", "--quiet", "--halt-after-episode", "3"});
  EXPECT_EQ(h.code, 75) << h.err;
  Outcome res = train({"--resume", cut, "--quiet"});
  ASSERT_EQ(res.code, 0) << res.err;
  EXPECT_EQ(read_all(fs::path(full) / "metrics.csv"), read_all(fs::path(cut) / "metrics.csv"));
  EXPECT_EQ(read_all(fs::path(full) / "eval.csv"), read_all(fs::path(cut) / "eval.csv"));
  // losses.csv keeps its columns across the swap (IPPO's and MAPPO's updates report the same).
  const std::string losses = read_all(fs::path(full) / "losses.csv");
  EXPECT_EQ(std::count(losses.begin(), losses.end(), '\n'), 5) << losses;
  EXPECT_EQ(losses.find(",,"), std::string::npos) << losses;
  EXPECT_EQ(losses, read_all(fs::path(cut) / "losses.csv"));

  // A checkpoint after the swap: the resume re-applies it (create, swap, load state).
  const std::string cut2 = dir("cut2");
  Outcome h2 = train({pipeline("ippo_smoke.json"), "--out", cut2, "--swap-at", "1=mappo",
                      "--checkpoint-every", "2", "--quiet", "--halt-after-episode", "3"});
  EXPECT_EQ(h2.code, 75) << h2.err;
  Outcome res2 = train({"--resume", cut2, "--quiet"});
  ASSERT_EQ(res2.code, 0) << res2.err;
  const std::string full2 = dir("full2");
  Outcome r2 =
      train({pipeline("ippo_smoke.json"), "--out", full2, "--swap-at", "1=mappo", "--quiet"});
  ASSERT_EQ(r2.code, 0) << r2.err;
  EXPECT_EQ(read_all(fs::path(full2) / "metrics.csv"), read_all(fs::path(cut2) / "metrics.csv"));
  EXPECT_EQ(read_all(fs::path(full2) / "losses.csv"), read_all(fs::path(cut2) / "losses.csv"));
}

// losses.csv: `episode`, then `<node id>.<field>` for every value of the update graph's metrics
// outputs in node order; one row per schedule episode (each runs the update graph), finite.
TEST_F(TrainCli, LossesCsvHoldsTheUpdateStatisticsOneFiniteRowPerUpdate) {
  struct Case {
    const char* file;
    int episodes;
    std::vector<std::string> columns;  // the whole header after `episode`
  };
  const std::vector<Case> cases = {
      {"mappo_smoke.json",
       4,
       {"update_actor.policy_loss", "update_actor.entropy", "update_actor.approx_kl",
        "update_actor.clip_fraction", "update_actor.grad_norm", "update_critic.value_loss",
        "update_critic.grad_norm", "update_critic.clip_fraction"}},
      {"qmix_smoke.json",
       5,
       {"update.td_loss", "update.q_taken", "update.td_target", "update.grad_norm",
        "update.replay_transitions"}},
      {"gacrl_smoke.json",
       3,
       {"adapt.performance", "adapt.performance_average", "adapt.performance_baseline",
        "adapt.entropy_coef", "update_actor.policy_loss", "update_actor.entropy",
        "update_actor.vae_loss", "update_actor.approx_kl", "update_actor.grad_norm",
        "update_critic.value_loss", "update_critic.grad_norm"}},
  };
  for (const Case& c : cases) {
    const std::string out = dir(c.file);
    Outcome r = train({pipeline(c.file), "--set", "schedule.episodes=" + std::to_string(c.episodes),
                       "--out", out, "--quiet", "--no-eval"});
    ASSERT_EQ(r.code, 0) << r.err;
    std::ifstream csv(fs::path(out) / "losses.csv");
    ASSERT_TRUE(csv.good()) << c.file << ": no losses.csv";
    std::string header, line;
    std::getline(csv, header);
    std::vector<std::string> expected = {"episode"};
    expected.insert(expected.end(), c.columns.begin(), c.columns.end());
    EXPECT_EQ(split(header, ','), expected) << c.file << ": " << header;
    int rows = 0;
    bool learned = false;  // some loss is not 0
    while (std::getline(csv, line)) {
      const std::vector<std::string> f = split(line, ',');
      ASSERT_EQ(f.size(), expected.size()) << c.file << ": " << line;
      EXPECT_EQ(f[0], std::to_string(rows)) << c.file;
      for (size_t i = 1; i < f.size(); ++i) {
        size_t used = 0;
        const double v = std::stod(f[i], &used);
        EXPECT_EQ(used, f[i].size()) << c.file << " " << expected[i] << ": " << f[i];
        EXPECT_TRUE(std::isfinite(v)) << c.file << " " << expected[i] << ": " << f[i];
        learned = learned || (expected[i].find("loss") != std::string::npos && v != 0.0);
        // QMIX's replay holds 8 envs x 25 steps more after each episode (it once logged 0 here
        // while writing one value past the end of its metrics record).
        if (expected[i] == "update.replay_transitions") {
          EXPECT_EQ(v, 200.0 * (rows + 1)) << line;
        }
      }
      ++rows;
    }
    EXPECT_EQ(rows, c.episodes) << c.file;
    EXPECT_TRUE(learned) << c.file;
  }
  // The reference policies have no update graph: no losses.csv.
  const std::string rnd = dir("random");
  Outcome r = train({pipeline("random.json"), "--out", rnd, "--quiet", "--no-eval"});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(fs::exists(fs::path(rnd) / "metrics.csv"));
  EXPECT_FALSE(fs::exists(fs::path(rnd) / "losses.csv"));
}

// A checkpoint from before losses.csv (no run.losses_csv_bytes): resuming cuts losses.csv to the
// rows of the episodes before the checkpoint's and ends with the uninterrupted run's file; a
// losses.csv that is missing then starts again from its header, with a warning.
TEST_F(TrainCli, ResumeFromACheckpointWithoutTheLossesLengthCutsLossesCsvByEpisode) {
  const std::vector<std::string> common = {pipeline("mappo_smoke.json"), "--checkpoint-every", "2",
                                           "--quiet", "--no-eval"};
  const std::string full = dir("full");
  std::vector<std::string> a = common;
  a.insert(a.end(), {"--out", full});
  Outcome r = train(a);
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string want = read_all(fs::path(full) / "losses.csv");
  ASSERT_GT(want.size(), 100u);

  auto halted_with_old_checkpoint = [&](const std::string& out) {
    std::vector<std::string> b = common;
    b.insert(b.end(), {"--out", out, "--halt-after-episode", "3"});
    Outcome h = train(b);
    EXPECT_EQ(h.code, 75) << h.err;
    const std::string ckpt = (fs::path(out) / "checkpoints" / "episode-000002.ckpt").string();
    auto state = mf::train::read_checkpoint(ckpt);
    ASSERT_TRUE(state.ok()) << state.status().message();
    EXPECT_EQ(state.value().ints.erase("run.losses_csv_bytes"), 1u);
    ASSERT_TRUE(mf::train::write_checkpoint(ckpt, state.value()).ok());
  };
  const std::string cut = dir("cut");
  halted_with_old_checkpoint(cut);
  Outcome res = train({"--resume", cut, "--quiet"});
  ASSERT_EQ(res.code, 0) << res.err;
  EXPECT_EQ(read_all(fs::path(cut) / "losses.csv"), want);

  const std::string gone = dir("gone");
  halted_with_old_checkpoint(gone);
  fs::remove(fs::path(gone) / "losses.csv");
  Outcome res2 = train({"--resume", gone, "--quiet"});
  ASSERT_EQ(res2.code, 0) << res2.err;
  EXPECT_NE(res2.err.find("losses.csv is missing"), std::string::npos) << res2.err;
  const std::string header = want.substr(0, want.find('\n') + 1);
  EXPECT_EQ(read_all(fs::path(gone) / "losses.csv"), header + want.substr(want.find("\n2,") + 1));
}

TEST_F(TrainCli, RefusesBadSwapsForeignDirectoriesAndCorruptedCheckpoints) {
  auto refused = [&](const std::vector<std::string>& args, const std::string& says) {
    Outcome r = train(args);
    EXPECT_EQ(r.code, 1) << r.err;
    EXPECT_NE(r.err.find(says), std::string::npos) << r.err;
  };
  const std::string ippo = pipeline("ippo_smoke.json");
  refused({ippo, "--out", dir("x1"), "--swap-at", "two=mappo"}, "not an integer");
  refused({ippo, "--out", dir("x2"), "--swap-at", "2mappo"}, "must be EPISODE=PLUGIN");
  refused({ippo, "--out", dir("x3"), "--swap-at", "0=mappo"}, "must be in [1, 3]");
  refused({ippo, "--out", dir("x4"), "--swap-at", "4=mappo"}, "must be in [1, 3]");
  refused({ippo, "--out", dir("x5"), "--swap-at", "2=no_such_plugin"}, "unknown plugin");
  EXPECT_FALSE(fs::exists(dir("x3")));  // refused before anything is written
  refused({"--resume", tmp_.string()}, "not a marlflow train run directory");

  const std::string run = dir("run");
  Outcome ok = train({pipeline("mappo_smoke.json"), "--out", run, "--quiet", "--no-eval",
                      "--checkpoint-every", "2", "--halt-after-episode", "3"});
  ASSERT_EQ(ok.code, 75) << ok.err;
  // A non-empty --out that holds this pipeline's run: points at --resume.
  refused({pipeline("mappo_smoke.json"), "--out", run}, "--resume");
  // A non-empty directory that is not a run is refused too; --force starts over in a run dir.
  const fs::path foreign = tmp_ / "foreign";
  fs::create_directories(foreign);
  { std::ofstream(foreign / "notes.txt") << "mine"; }
  refused({pipeline("mappo_smoke.json"), "--out", foreign.string()}, "not a marlflow train run");
  Outcome forced = train(
      {pipeline("mappo_smoke.json"), "--out", foreign.string(), "--force", "--quiet", "--no-eval"});
  EXPECT_EQ(forced.code, 0) << forced.err;
  EXPECT_EQ(read_all(foreign / "notes.txt"), "mine");  // only run-directory entries are removed
  EXPECT_TRUE(fs::exists(foreign / "summary.json"));
  const fs::path ckpt = fs::path(run) / "checkpoints" / "episode-000002.ckpt";
  std::string bytes = read_all(ckpt);
  ASSERT_GT(bytes.size(), 100u);
  bytes[bytes.size() / 2] = static_cast<char>(bytes[bytes.size() / 2] ^ 0x10);
  {
    std::ofstream f(ckpt, std::ios::binary | std::ios::trunc);
    f << bytes;
  }
  refused({"--resume", run}, ckpt.string());

  // An edited pipeline.json is refused by its hash; when manifest.json names another marlflow
  // revision the error says so, since that build's defaults enter the hash too.
  const fs::path pj = fs::path(run) / "pipeline.json";
  nlohmann::json edited = nlohmann::json::parse(read_all(pj));
  edited["schedule"]["episodes"] = 5;
  { std::ofstream(pj, std::ios::trunc) << edited.dump(2); }
  refused({"--resume", run}, "(edited?)");
  const fs::path mj = fs::path(run) / "manifest.json";
  nlohmann::json manifest = nlohmann::json::parse(read_all(mj));
  manifest["marlflow_revision"] = "0123456789abcdef";
  { std::ofstream(mj, std::ios::trunc) << manifest.dump(2); }
  refused({"--resume", run}, "made by marlflow 0123456789abcdef");
}

}  // namespace

// marlflow report groups finished runs by pipeline (one seed each) and pools their evaluation
// episodes: the table's mean is the mean over every eval.csv row of the group.
TEST_F(TrainCli, ReportPoolsTheSeedsOfEachPipelineAndRefusesARepeatedSeed) {
  const std::string m1 = dir("m1"), m2 = dir("m2"), i1 = dir("i1");
  for (const auto& [p, seed, out] :
       {std::tuple{"mappo_smoke.json", "1", m1}, std::tuple{"mappo_smoke.json", "2", m2},
        std::tuple{"ippo_smoke.json", "1", i1}}) {
    Outcome r = train({pipeline(p), "--seed", seed, "--out", out, "--quiet"});
    ASSERT_EQ(r.code, 0) << r.err;
  }
  double sum = 0;
  int n = 0;
  for (const std::string& d : {m1, m2}) {
    std::stringstream csv(read_all(fs::path(d) / "eval.csv"));
    std::string line;
    std::getline(csv, line);
    ASSERT_EQ(line.rfind("episode,raw_return,", 0), 0u) << line;
    while (std::getline(csv, line)) {
      sum += std::stod(line.substr(line.find(',') + 1));
      ++n;
    }
  }
  ASSERT_EQ(n, 200);
  const fs::path table = tmp_ / "results.md";
  const fs::path err = tmp_ / "report_err.txt";
  ASSERT_EQ(wait_code(spawn({"report", m1, m2, i1, "--out", table.string()}, err)), 0)
      << read_all(err);
  const std::string text = read_all(table);
  char mean[32];
  std::snprintf(mean, sizeof mean, "%.3f", sum / n);
  EXPECT_NE(text.find("| mappo-smoke | raw_return | " + std::string(mean) + " ± "),
            std::string::npos)
      << text;
  EXPECT_NE(text.find(" | 200 | 2 | "), std::string::npos) << text;  // episodes, seeds
  EXPECT_NE(text.find("| ippo-smoke | raw_return | "), std::string::npos) << text;
  EXPECT_NE(text.find(" | 100 | 1 | "), std::string::npos) << text;

  EXPECT_EQ(wait_code(spawn({"report", m1, m1}, err)), 1);
  EXPECT_NE(read_all(err).find("seed 1"), std::string::npos) << read_all(err);
  fs::remove(fs::path(m2) / "eval.csv");
  EXPECT_EQ(wait_code(spawn({"report", m1, m2}, err)), 1);
  EXPECT_NE(read_all(err).find((fs::path(m2) / "eval.csv").string()), std::string::npos)
      << read_all(err);
}

// `eval --set ... --tag` evaluates a trained GACRL policy at another team size (its weights do
// not depend on N) into eval-<tag>.csv beside eval.csv, which stays as it was; `report --tag`
// reads the tagged files. --set without --tag and a bad tag are refused.
TEST_F(TrainCli, TaggedEvaluationInAnotherSettingSitsBesideEvalCsv) {
  const std::string g = dir("g");
  Outcome r =
      train({pipeline("gacrl_smoke.json"), "--set", "schedule.episodes=3", "--out", g, "--quiet"});
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string before = read_all(fs::path(g) / "eval.csv");
  const fs::path err = tmp_ / "eval_err.txt";
  ASSERT_EQ(wait_code(spawn({"eval", g, "--episodes", "10", "--set",
                             "resources.env.params.agents=6", "--tag", "n6"},
                            err)),
            0)
      << read_all(err);
  EXPECT_EQ(read_all(fs::path(g) / "eval.csv"), before);
  const json j = read_json(fs::path(g) / "eval-n6.json");
  EXPECT_EQ(j.at("tag"), "n6");
  EXPECT_EQ(j.at("set").at(0), "resources.env.params.agents=6");
  std::stringstream csv(read_all(fs::path(g) / "eval-n6.csv"));
  std::string line;
  int rows = 0;
  std::getline(csv, line);
  while (std::getline(csv, line)) rows += line.empty() ? 0 : 1;
  EXPECT_EQ(rows, 10);
  // Six agents: more colliding pairs are possible, and a different episode than at N = 3.
  EXPECT_NE(read_all(fs::path(g) / "eval-n6.csv").substr(0, 200), before.substr(0, 200));

  const fs::path table = tmp_ / "n6.md";
  ASSERT_EQ(wait_code(spawn({"report", g, "--tag", "n6", "--out", table.string()}, err)), 0)
      << read_all(err);
  EXPECT_NE(read_all(table).find("| gacrl-smoke@n6 | raw_return | "), std::string::npos)
      << read_all(table);

  EXPECT_EQ(wait_code(spawn({"eval", g, "--set", "resources.env.params.agents=6"}, err)), 1);
  EXPECT_NE(read_all(err).find("--tag"), std::string::npos) << read_all(err);
  EXPECT_EQ(wait_code(spawn({"eval", g, "--tag", "a/x"}, err)), 1);
  EXPECT_NE(read_all(err).find("'/'"), std::string::npos) << read_all(err);
  EXPECT_EQ(wait_code(spawn({"report", g, "--tag", "n12"}, err)), 1);
  EXPECT_NE(read_all(err).find("eval-n12.csv"), std::string::npos) << read_all(err);
}
