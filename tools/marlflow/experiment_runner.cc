#include "tools/marlflow/experiment_runner.h"

#include <fcntl.h>
#include <sched.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <thread>

#include "tools/marlflow/commands.h"
#include "tools/report/figures.h"
#include "tools/report/html_report.h"
#include "tools/report/run_results.h"
#include "tools/train/checkpoint.h"
#include "tools/train/run_dir.h"

namespace mf::cli {
namespace {

namespace fs = std::filesystem;
using nlohmann::ordered_json;
using train::RunFile;

[[noreturn]] void fail(const std::string& message) {
  std::cerr << "error: " << message << "\n";
  throw Exit{1};
}

const char* kReplayTag = "replay";  // eval-replay-record.json: never touches eval.csv

enum class Action { kReuse, kTrain, kRetrain, kResume, kEvaluate };

const char* action_name(Action a) {
  switch (a) {
    case Action::kReuse:
      return "reuse";
    case Action::kTrain:
      return "train";
    case Action::kRetrain:
      return "retrain";
    case Action::kResume:
      return "resume";
    case Action::kEvaluate:
      return "evaluate";
  }
  return "?";
}

struct PlannedRun {
  const report::ExperimentRun* entry = nullptr;
  uint64_t seed = 0;
  std::string dir;
  std::string log;
  Action action = Action::kTrain;
  std::string why;      // for retrain: what differs
  bool record = false;  // record a replay (first seed of a label, none there yet)
  double seconds = 0.0;
  int exit_code = 0;
};

// What to do with the run directory `dir` for a run of a pipeline with `hash`, `seed`, `sets`.
void plan(PlannedRun* p, const std::string& hash, const std::vector<std::string>& sets) {
  auto opened = train::RunDirectory::open(p->dir);
  if (!opened.ok()) {
    p->action = Action::kTrain;
    return;
  }
  auto run = opened.value().read_run();
  if (!run.ok()) {
    p->action = Action::kRetrain;
    p->why = run.status().message();
    return;
  }
  const ordered_json& r = run.value();
  std::vector<std::string> recorded;
  if (r.contains("sets") && r["sets"].is_array())
    for (const auto& s : r["sets"])
      if (s.is_string()) recorded.push_back(s.get<std::string>());
  if (r.value("pipeline_hash", "") != hash) {
    p->action = Action::kRetrain;
    p->why = "pipeline hash " + r.value("pipeline_hash", std::string("?")) + ", now " + hash;
  } else if (r.value("seed", uint64_t{0}) != p->seed) {
    p->action = Action::kRetrain;
    p->why = "seed " + std::to_string(r.value("seed", uint64_t{0}));
  } else if (recorded != sets) {
    p->action = Action::kRetrain;
    p->why = "other --set overrides";
  } else if (!r.value("swap_at", ordered_json::array()).empty()) {
    p->action = Action::kRetrain;
    p->why = "a run with --swap-at";
  } else if (!opened.value().has(RunFile::kSummary)) {
    p->action = Action::kResume;
  } else if (!opened.value().has(RunFile::kEvalCsv)) {
    p->action = Action::kEvaluate;
  } else {
    p->action = Action::kReuse;
  }
}

// The child processes of one planned run, in order (training, then the replay recording).
std::vector<std::vector<std::string>> commands_of(const PlannedRun& p, int threads, int record) {
  std::vector<std::vector<std::string>> cmds;
  const std::string t = std::to_string(threads);
  switch (p.action) {
    case Action::kReuse:
      break;
    case Action::kTrain:
    case Action::kRetrain: {
      std::vector<std::string> c = {
          "train", p.entry->pipeline, "--seed", std::to_string(p.seed), "--out", p.dir, "--threads",
          t,       "--quiet",         "--force"};
      for (const auto& s : p.entry->sets) {
        c.push_back("--set");
        c.push_back(s);
      }
      cmds.push_back(std::move(c));
      break;
    }
    case Action::kResume:
      cmds.push_back({"train", "--resume", p.dir, "--threads", t, "--quiet"});
      break;
    case Action::kEvaluate:
      cmds.push_back({"eval", p.dir, "--threads", t});
      break;
  }
  if (p.record)
    cmds.push_back(
        {"eval", p.dir, "--threads", t, "--tag", kReplayTag, "--record", std::to_string(record)});
  return cmds;
}

// Starts this binary with `args`, output appended to `log`, pinned to `cores` (when the machine
// has them), ended with SIGTERM if this process dies.
pid_t spawn(const std::vector<std::string>& args, const std::string& log,
            const std::vector<int>& cores) {
  const pid_t parent = ::getpid();
  const pid_t pid = ::fork();
  if (pid != 0) return pid;
  ::prctl(PR_SET_PDEATHSIG, SIGTERM);
  if (::getppid() != parent) ::_exit(126);
  const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  if (fd >= 0) {
    ::dup2(fd, 1);
    ::dup2(fd, 2);
  }
  if (!cores.empty()) {
    cpu_set_t set;
    CPU_ZERO(&set);
    for (int c : cores) CPU_SET(c, &set);
    ::sched_setaffinity(0, sizeof set, &set);  // best effort: a restricted cpuset may refuse
  }
  std::vector<char*> argv;
  static char self[] = "/proc/self/exe";
  argv.push_back(self);
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  ::execv(self, argv.data());
  std::fprintf(stderr, "marlflow compare: cannot run /proc/self/exe\n");
  ::_exit(127);
}

int exit_code_of(int status) {
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  if (WIFSIGNALED(status)) return 128 + WTERMSIG(status);
  return 1;
}

std::string tail_of(const std::string& file, size_t lines) {
  std::ifstream f(file);
  std::vector<std::string> all;
  for (std::string line; std::getline(f, line);) all.push_back(line);
  std::string out;
  for (size_t i = all.size() > lines ? all.size() - lines : 0; i < all.size(); ++i)
    out += "    " + all[i] + "\n";
  return out;
}

void write_or_fail(const std::string& path, const std::string& text) {
  Status st = train::write_file_atomic(path, text);
  if (!st.ok()) fail(path + ": " + st.message());
}

}  // namespace

void run_experiment(const report::Experiment& ex, const ExperimentOptions& options) {
  const auto started = std::chrono::steady_clock::now();
  std::error_code ec;
  fs::create_directories(fs::path(options.out) / "logs", ec);
  if (ec) fail(options.out + ": cannot create the experiment folder: " + ec.message());

  // 1. Every run's pipeline loads with its overrides (before anything is trained).
  std::vector<PlannedRun> runs;
  std::map<std::string, std::string> pipeline_names;  // label -> pipeline name
  bool bad = false;
  for (const report::ExperimentRun& entry : ex.runs) {
    for (size_t k = 0; k < entry.seeds.size(); ++k) {
      PipelineArgs pa;
      pa.file = entry.pipeline;
      pa.seed = entry.seeds[k];
      pa.sets = entry.sets;
      LoadResult r = load_pipeline(pa);
      if (!r.ok()) {
        std::cerr << ex.file << ":" << entry.pointer << ": label '" << entry.label
                  << "': the pipeline does not load with these overrides (above)\n";
        bad = true;
        break;
      }
      pipeline_names[entry.label] = r.pipeline->name;
      PlannedRun p;
      p.entry = &entry;
      p.seed = entry.seeds[k];
      p.dir =
          (fs::path(options.out) / "runs" / entry.label / ("s" + std::to_string(p.seed))).string();
      p.log =
          (fs::path(options.out) / "logs" / (entry.label + "-s" + std::to_string(p.seed) + ".log"))
              .string();
      plan(&p, train::pipeline_hash(r.pipeline->canonical), entry.sets);
      auto replay = report::read_replay(p.dir, kReplayTag);
      p.record = k == 0 && ex.record > 0 &&
                 (p.action != Action::kReuse || !replay.ok() || replay.value().is_null());
      runs.push_back(std::move(p));
    }
  }
  if (bad) throw Exit{1};

  // 2. The plan.
  int to_run = 0;
  for (const PlannedRun& p : runs) {
    if (!options.quiet || p.action != Action::kReuse)
      std::cout << "  " << p.entry->label << " seed " << p.seed << ": " << action_name(p.action)
                << (p.why.empty() ? "" : " (" + p.why + ")") << (p.record ? " + replay" : "")
                << "  " << p.dir << "\n";
    if (p.action != Action::kReuse || p.record) ++to_run;
  }
  const int hw = std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  const int jobs = std::max(1, std::min(options.jobs, std::max(1, to_run)));
  const int threads = std::max(1, hw / jobs);
  std::cout << ex.name << ": " << runs.size() << " runs, " << to_run << " to run, " << jobs
            << " side by side with " << threads << " thread" << (threads == 1 ? "" : "s")
            << " each; logs in " << (fs::path(options.out) / "logs").string() << "\n"
            << std::flush;

  // 3. The job pool: slot s runs on cores [s * threads, (s + 1) * threads).
  struct Slot {
    pid_t pid = -1;
    size_t run = 0;
    std::vector<std::vector<std::string>> pending;
    std::chrono::steady_clock::time_point started;
  };
  std::vector<Slot> slots(static_cast<size_t>(jobs));
  size_t next = 0;
  int done = 0;
  auto cores_of = [&](size_t slot) {
    std::vector<int> cores;
    if (jobs * threads <= hw)
      for (int c = 0; c < threads; ++c) cores.push_back(static_cast<int>(slot) * threads + c);
    return cores;
  };
  auto start_next_command = [&](size_t s) {
    Slot& slot = slots[s];
    std::vector<std::string> cmd = std::move(slot.pending.front());
    slot.pending.erase(slot.pending.begin());
    std::ofstream(runs[slot.run].log, std::ios::app) << "$ marlflow " << [&] {
      std::string line;
      for (const auto& a : cmd) line += (line.empty() ? "" : " ") + a;
      return line;
    }() << "\n";
    slot.pid = spawn(cmd, runs[slot.run].log, cores_of(s));
    if (slot.pid < 0) fail("fork failed");
  };
  auto fill = [&]() {
    for (size_t s = 0; s < slots.size(); ++s) {
      while (slots[s].pid < 0 && next < runs.size()) {
        const size_t r = next++;
        auto cmds = commands_of(runs[r], threads, ex.record);
        if (cmds.empty()) continue;
        slots[s].run = r;
        slots[s].pending = std::move(cmds);
        slots[s].started = std::chrono::steady_clock::now();
        start_next_command(s);
      }
    }
  };
  fill();
  for (;;) {
    bool busy = false;
    for (const Slot& s : slots) busy = busy || s.pid > 0;
    if (!busy) break;
    int status = 0;
    const pid_t pid = ::wait(&status);
    if (pid < 0) break;
    for (size_t s = 0; s < slots.size(); ++s) {
      Slot& slot = slots[s];
      if (slot.pid != pid) continue;
      slot.pid = -1;
      PlannedRun& p = runs[slot.run];
      p.exit_code = exit_code_of(status);
      if (p.exit_code == 0 && !slot.pending.empty()) {
        start_next_command(s);
        break;
      }
      p.seconds =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - slot.started).count();
      ++done;
      char secs[32];
      std::snprintf(secs, sizeof secs, "%.1f", p.seconds);
      std::cout << "  [" << done << "/" << to_run << "] " << p.entry->label << " seed " << p.seed
                << (p.exit_code == 0
                        ? ": done in " + std::string(secs) + " s"
                        : ": FAILED (exit " + std::to_string(p.exit_code) + "), log " + p.log)
                << "\n"
                << std::flush;
      slot.pending.clear();
      break;
    }
    fill();
  }
  std::string failures;
  for (const PlannedRun& p : runs)
    if (p.exit_code != 0)
      failures += "  " + p.entry->label + " seed " + std::to_string(p.seed) + " (exit " +
                  std::to_string(p.exit_code) + "): " + p.log + "\n" + tail_of(p.log, 5);
  if (!failures.empty()) {
    std::cerr << "error: runs failed; their folders are kept (a second compare resumes them):\n"
              << failures;
    throw Exit{1};
  }

  // 4. Results.
  std::vector<report::LabelRuns> labels;
  std::vector<ordered_json> grids;
  std::vector<report::Replay> replays;
  for (const report::ExperimentRun& entry : ex.runs) {
    report::LabelRuns label;
    label.label = entry.label;
    label.pipeline = pipeline_names[entry.label];
    label.reference = entry.reference;
    for (const PlannedRun& p : runs) {
      if (p.entry != &entry) continue;
      auto rec = report::read_run(p.dir);
      if (!rec.ok()) fail(rec.status().message());
      rec.value().label = entry.label;
      label.runs.push_back(std::move(rec.value()));
      auto replay = report::read_replay(p.dir, kReplayTag);
      if (!replay.ok()) fail(replay.status().message());
      if (!replay.value().is_null())
        replays.push_back(report::Replay{entry.label, p.seed, std::move(replay.value())});
    }
    labels.push_back(std::move(label));
    grids.push_back(entry.grid);
  }
  const ordered_json results = report::results_json(ex.name, labels, options.stats, grids);
  const fs::path out(options.out);
  write_or_fail((out / "results.json").string(), train::json_file_text(results));
  write_or_fail((out / "results.csv").string(), report::results_csv(results));
  const std::string md = "# " + ex.name + "\n\n" +
                         (ex.description.empty() ? "" : ex.description + "\n\n") +
                         report::results_markdown(results, options.precision);
  write_or_fail((out / "results.md").string(), md);
  write_or_fail((out / "marl_eval.json").string(), report::marl_eval_json(labels).dump() + "\n");
  std::vector<report::Figure> figures;
  if (options.figures) {
    auto f = report::write_comparison_figures(results, labels, (out / "figures").string());
    if (!f.ok()) fail(f.status().message());
    figures = std::move(f.value());
    if (!options.sensitivity_metrics.empty()) {
      auto s = report::write_sensitivity_figures(results, options.sensitivity_metrics,
                                                 (out / "figures").string());
      if (!s.ok()) fail(s.status().message());
      figures.insert(figures.end(), s.value().begin(), s.value().end());
    }
  }
  std::string html_path;
  if (options.html) {
    report::HtmlReportInputs in;
    in.title = ex.name + (ex.description.empty() ? "" : ": " + ex.description);
    in.results = results;
    in.labels = labels;
    in.figures = figures;
    in.replays = std::move(replays);
    auto html = report::render_report_html(in);
    if (!html.ok()) fail(html.status().message());
    html_path = (out / "report.html").string();
    write_or_fail(html_path, html.value());
  }

  // compare.json: how this invocation went (not a result: wall times differ between machines).
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  ordered_json log = {{"experiment", ex.name}, {"file", ex.file},
                      {"jobs", jobs},          {"threads_per_job", threads},
                      {"wall_s", wall},        {"runs", ordered_json::array()}};
  for (const PlannedRun& p : runs) {
    log["runs"].push_back({{"label", p.entry->label},
                           {"seed", p.seed},
                           {"dir", p.dir},
                           {"action", action_name(p.action)},
                           {"seconds", p.seconds}});
  }
  write_or_fail((out / "compare.json").string(), train::json_file_text(log));

  std::cout << "\n" << report::results_markdown(results, options.precision) << "\n";
  char wall_text[64];
  std::snprintf(wall_text, sizeof wall_text, "%.1f", wall);
  std::cout << "wall time " << wall_text << " s (" << to_run << " of " << runs.size()
            << " runs trained, evaluated or recorded; " << jobs << " side by side)\n";
  std::cout << "wrote " << (out / "results.md").string() << ", results.csv, results.json, "
            << "marl_eval.json" << (figures.empty() ? "" : ", figures/") << "\n";
  if (!html_path.empty()) std::cout << "report: " << html_path << "\n";
}

}  // namespace mf::cli
