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

#include "tools/dist/dist.h"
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
  int rank = 0;  // under mpirun: the rank that runs it
};

// Messages between the ranks of a distributed experiment (tools/dist; tag 1 is the heartbeat).
enum Tag : int {
  kPlanTag = 10,      // worker -> 0: its plan, to be the same as rank 0's
  kGoTag = 11,        // 0 -> worker: every rank planned alike; start
  kRunDoneTag = 12,   // worker -> 0: "index exit_code seconds" of one run of its share
  kRankDoneTag = 13,  // worker -> 0: its share is done
  kEndTag = 14,       // 0 -> worker: nothing more to do; finish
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

// Starts this binary with `args` in the environment `env`, output appended to `log`, pinned to
// `cores` (when the machine has them), ended with SIGTERM if this process dies.
pid_t spawn(const std::vector<std::string>& args, const std::string& log,
            const std::vector<int>& cores, const std::vector<std::string>& env) {
  std::vector<char*> envp;  // made before fork: the child only calls async-signal-safe functions
  for (const auto& e : env) envp.push_back(const_cast<char*>(e.c_str()));
  envp.push_back(nullptr);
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
  ::execve(self, argv.data(), envp.data());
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

// The cores this process may run on. Ranks of an mpirun job on one host that were not bound to
// cores of their own (mpirun binds only up to 2 ranks by default) split them by local rank.
std::vector<int> cores_of_this_process() {
  std::vector<int> cores;
  cpu_set_t set;
  CPU_ZERO(&set);
  if (::sched_getaffinity(0, sizeof set, &set) == 0)
    for (int c = 0; c < CPU_SETSIZE; ++c)
      if (CPU_ISSET(c, &set)) cores.push_back(c);
  const int hw = std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  if (cores.empty())
    for (int c = 0; c < hw; ++c) cores.push_back(c);
  const dist::World& w = dist::world();
  if (w.local_size > 1 && static_cast<int>(cores.size()) >= hw) {
    const size_t per = std::max<size_t>(1, cores.size() / static_cast<size_t>(w.local_size));
    const size_t first = (static_cast<size_t>(w.local_rank) * per) % cores.size();
    cores = std::vector<int>(cores.begin() + static_cast<std::ptrdiff_t>(first),
                             cores.begin() + static_cast<std::ptrdiff_t>(first + per));
  }
  return cores;
}

// What a rank planned, one line per run: rank 0 compares every rank's with its own.
std::string plan_text(const std::vector<PlannedRun>& runs) {
  std::string text;
  for (const PlannedRun& p : runs)
    text += p.entry->label + " seed " + std::to_string(p.seed) + ": " + action_name(p.action) +
            (p.record ? " + replay" : "") + "  " + p.dir + "\n";
  return text;
}

// The first line where two plans differ.
std::string first_difference(const std::string& a, const std::string& b) {
  std::istringstream x(a), y(b);
  std::string la, lb;
  for (;;) {
    const bool ga = static_cast<bool>(std::getline(x, la)),
               gb = static_cast<bool>(std::getline(y, lb));
    if (!ga && !gb) return "";
    if (!ga) la = "(nothing)";
    if (!gb) lb = "(nothing)";
    if (la != lb) return "rank 0: " + la + "; there: " + lb;
  }
}

}  // namespace

void add_experiment_run_options(CLI::App* cmd, ExperimentOptions* options) {
  cmd->add_option("--jobs", options->jobs,
                  "trainings side by side, each on its own cores (under mpirun: on each rank)")
      ->check(CLI::Range(1, 256));
  cmd->add_option("--rank-timeout", options->rank_timeout_s,
                  "under mpirun: seconds a rank may go without a word from one it waits on "
                  "before it ends the job, naming it (default 60)")
      ->check(CLI::Range(1.0, 86400.0));
}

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

  // 2. The plan; under mpirun, the runs that need work dealt round-robin over the ranks.
  const dist::World& world = dist::world();
  const bool on_ranks = world.size > 1;
  const bool lead = world.rank == 0;  // prints, and writes the results
  int to_run = 0;
  for (PlannedRun& p : runs) {
    if (lead && (!options.quiet || p.action != Action::kReuse))
      std::cout << "  " << p.entry->label << " seed " << p.seed << ": " << action_name(p.action)
                << (p.why.empty() ? "" : " (" + p.why + ")") << (p.record ? " + replay" : "")
                << "  " << p.dir << "\n";
    if (p.action != Action::kReuse || p.record) p.rank = to_run++ % world.size;
  }
  const std::vector<int> cores = cores_of_this_process();
  const int hw = static_cast<int>(cores.size());
  int mine = 0;
  for (const PlannedRun& p : runs)
    if ((p.action != Action::kReuse || p.record) && p.rank == world.rank) ++mine;
  const int jobs = std::max(1, std::min(options.jobs, std::max(1, mine)));
  const int threads = std::max(1, hw / jobs);
  if (lead) {
    std::cout << ex.name << ": " << runs.size() << " runs, " << to_run << " to run, ";
    if (on_ranks) std::cout << "over " << world.size << " MPI ranks, on each ";
    std::cout << jobs << " side by side with " << threads << " thread" << (threads == 1 ? "" : "s")
              << " each; logs in " << (fs::path(options.out) / "logs").string() << "\n";
    if (on_ranks)
      for (int r = 0; r < world.size; ++r) {
        int share = 0;
        for (const PlannedRun& p : runs)
          if ((p.action != Action::kReuse || p.record) && p.rank == r) ++share;
        std::cout << "  rank " << r << ": " << world.places[static_cast<size_t>(r)] << ", " << share
                  << " run" << (share == 1 ? "" : "s") << "\n";
      }
    std::cout << std::flush;
  }

  // Rank 0 waits on every other rank, each of them on rank 0; a silent one ends the job.
  std::vector<int> peers;
  if (on_ranks) {
    if (lead)
      for (int r = 1; r < world.size; ++r) peers.push_back(r);
    else
      peers.push_back(0);
  }
  dist::Watch watch(peers,
                    std::chrono::milliseconds(static_cast<int64_t>(options.rank_timeout_s * 1e3)));
  const auto nap = [] { std::this_thread::sleep_for(std::chrono::milliseconds(20)); };
  if (on_ranks) {
    // Nothing is written before every rank has planned, and from the same folder.
    const std::string planned = plan_text(runs);
    if (lead) {
      int waiting = world.size - 1;
      while (waiting > 0) {
        for (const dist::Message& m : watch.poll()) {
          if (m.tag != kPlanTag) continue;
          if (m.text != planned)
            dist::abort_job("error: rank " + std::to_string(m.from) + " (" +
                                world.places[static_cast<size_t>(m.from)] +
                                ") planned differently from rank 0 (" +
                                first_difference(planned, m.text) +
                                "): every rank must read the same experiment and the same "
                                "--out folder, on a file system they share",
                            1);
          --waiting;
        }
        if (waiting > 0) nap();
      }
      for (int r = 1; r < world.size; ++r) dist::send(r, kGoTag, "");
    } else {
      dist::send(0, kPlanTag, planned);
      for (bool go = false; !go;) {
        for (const dist::Message& m : watch.poll()) go = go || m.tag == kGoTag;
        if (!go) nap();
      }
    }
  }
  const std::vector<std::string> child_env = dist::child_environment();

  // 3. The job pool: slot s runs on cores [s * threads, (s + 1) * threads) of this process's.
  struct Slot {
    pid_t pid = -1;
    size_t run = 0;
    std::vector<std::vector<std::string>> pending;
    std::chrono::steady_clock::time_point started;
  };
  std::vector<Slot> slots(static_cast<size_t>(jobs));
  // Per run: picked (started, or nothing to do), launched (a command started), finished.
  std::vector<char> taken(runs.size(), 0), launched(runs.size(), 0), finished(runs.size(), 0);
  int done = 0;
  auto cores_of = [&](size_t slot) {
    std::vector<int> mine_cores;
    if (jobs * threads <= hw)
      for (int c = 0; c < threads; ++c)
        mine_cores.push_back(cores[slot * static_cast<size_t>(threads) + static_cast<size_t>(c)]);
    return mine_cores;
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
    slot.pid = spawn(cmd, runs[slot.run].log, cores_of(s), child_env);
    if (slot.pid < 0) fail("fork failed");
  };
  // What a label's runs have taken so far: the longest finished one, or the time a running one
  // has been going (a lower bound of its cost).
  auto label_seconds = [&](const report::ExperimentRun* entry) {
    double t = 0.0;
    for (size_t r = 0; r < runs.size(); ++r)
      if (runs[r].entry == entry && finished[r]) t = std::max(t, runs[r].seconds);
    const auto now = std::chrono::steady_clock::now();
    for (const Slot& slot : slots)
      if (slot.pid > 0 && runs[slot.run].entry == entry)
        t = std::max(t, std::chrono::duration<double>(now - slot.started).count());
    return t;
  };
  // The run a free slot starts next. First one run of each label that has none launched yet, in
  // file order, so that every label's cost shows; then a run of the label that has taken longest
  // so far (file order among equals). Longest first keeps the long runs from starting last and
  // leaving one slot working alone at the end (the report's 3 seeds on 2 jobs: 178-181 s in file
  // order, 154-157 s so, the bound of their summed times 153 s). The runs are independent: the
  // order changes only the wall time, never a number.
  auto pick = [&]() -> size_t {
    size_t best = runs.size();
    double best_seconds = -1.0;
    for (size_t r = 0; r < runs.size(); ++r) {
      if (taken[r] || runs[r].rank != world.rank) continue;
      bool label_started = false;
      for (size_t q = 0; q < runs.size(); ++q)
        label_started = label_started || (launched[q] && runs[q].entry == runs[r].entry);
      if (!label_started) return r;
      const double t = label_seconds(runs[r].entry);
      if (t > best_seconds) {
        best = r;
        best_seconds = t;
      }
    }
    return best;
  };
  auto fill = [&]() {
    for (size_t s = 0; s < slots.size(); ++s) {
      for (size_t r; slots[s].pid < 0 && (r = pick()) < runs.size();) {
        taken[r] = 1;
        auto cmds = commands_of(runs[r], threads, ex.record);
        if (cmds.empty()) continue;
        launched[r] = 1;
        slots[s].run = r;
        slots[s].pending = std::move(cmds);
        slots[s].started = std::chrono::steady_clock::now();
        start_next_command(s);
      }
    }
  };
  auto report_done = [&](const PlannedRun& p) {
    ++done;
    char secs[32];
    std::snprintf(secs, sizeof secs, "%.1f", p.seconds);
    std::cout << "  [" << done << "/" << to_run << "] " << p.entry->label << " seed " << p.seed
              << (p.exit_code == 0
                      ? ": done in " + std::string(secs) + " s"
                      : ": FAILED (exit " + std::to_string(p.exit_code) + "), log " + p.log)
              << (on_ranks ? " (rank " + std::to_string(p.rank) + ")" : "") << "\n"
              << std::flush;
  };
  // A child that ended: the next command of its run, or the run is done.
  auto child_ended = [&](pid_t pid, int status) {
    for (size_t s = 0; s < slots.size(); ++s) {
      Slot& slot = slots[s];
      if (slot.pid != pid) continue;
      slot.pid = -1;
      PlannedRun& p = runs[slot.run];
      p.exit_code = exit_code_of(status);
      if (p.exit_code == 0 && !slot.pending.empty()) {
        start_next_command(s);
        return;
      }
      p.seconds =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - slot.started).count();
      finished[slot.run] = 1;
      slot.pending.clear();
      if (lead) {
        report_done(p);
      } else {
        char text[96];
        std::snprintf(text, sizeof text, "%zu %d %.17g", slot.run, p.exit_code, p.seconds);
        dist::send(0, kRunDoneTag, text);
      }
      return;
    }
  };
  bool share_done_sent = false, ended = false;
  auto on_message = [&](const dist::Message& m) {
    if (lead && m.tag == kRunDoneTag) {
      size_t index = 0;
      int code = 0;
      double seconds = 0.0;
      std::istringstream in(m.text);
      in >> index >> code >> seconds;
      if (!in || index >= runs.size() || runs[index].rank != m.from)
        dist::abort_job("error: rank " + std::to_string(m.from) +
                            " reported a run that is not its own: '" + m.text + "'",
                        1);
      runs[index].exit_code = code;
      runs[index].seconds = seconds;
      report_done(runs[index]);
    } else if (lead && m.tag == kRankDoneTag) {
      dist::send(m.from, kEndTag, "");  // after every heartbeat sent to it: nothing is left
      watch.forget(m.from);
    } else if (!lead && m.tag == kEndTag) {
      ended = true;
    }
  };
  fill();
  for (;;) {
    bool busy = false;
    for (const Slot& s : slots) busy = busy || s.pid > 0;
    if (!busy) {
      if (!on_ranks) break;
      if (lead && peers.end() == std::find_if(peers.begin(), peers.end(),
                                              [&](int r) { return watch.watching(r); }))
        break;
      if (!lead && !share_done_sent) {
        dist::send(0, kRankDoneTag, "");
        share_done_sent = true;
      }
      if (ended) break;
    }
    int status = 0;
    if (!on_ranks) {
      const pid_t pid = ::wait(&status);
      if (pid < 0) break;
      child_ended(pid, status);
    } else if (const pid_t pid = ::waitpid(-1, &status, WNOHANG); pid > 0) {
      child_ended(pid, status);
    } else {
      for (const dist::Message& m : watch.poll()) on_message(m);
      nap();
    }
    fill();
  }
  if (on_ranks) {
    dist::release_peers();
    if (!lead) return;  // rank 0 reports this rank's runs and writes the results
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
  ordered_json log = {{"experiment", ex.name},        {"file", ex.file},
                      {"ranks", world.size},          {"jobs", jobs},
                      {"threads_per_job", threads},   {"wall_s", wall},
                      {"runs", ordered_json::array()}};
  for (const PlannedRun& p : runs) {
    log["runs"].push_back({{"label", p.entry->label},
                           {"seed", p.seed},
                           {"dir", p.dir},
                           {"action", action_name(p.action)},
                           {"seconds", p.seconds},
                           {"rank", p.rank}});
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
