// marlflow train PIPELINE [--seed S] [--threads T] [--set k=v] [--out DIR] [--checkpoint-every K]
//                [--swap-at EPISODE=PLUGIN]... [--quiet] [--no-eval] [--force]
// marlflow train --resume RUN_DIR [--threads T]
// Runs the schedule one schedule episode at a time through mf::train::TrainSession, writes the run
// directory (mf::train::RunDirectory; layout in docs/cli.md) and evaluates at the end.
#include <signal.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "git_revision.h"  // generated at build time: MF_GIT_REVISION, MF_GIT_DIRTY
#include "graph/plugin_loader.h"
#include "graph/report.h"
#include "operators/nn/simd.h"
#include "tools/dist/dist.h"
#include "tools/marlflow/commands.h"
#include "tools/train/checkpoint.h"
#include "tools/train/data_parallel.h"
#include "tools/train/evaluator.h"
#include "tools/train/run_dir.h"
#include "tools/train/train_session.h"
#include "tools/train/update_log.h"
#ifndef MF_CXX_FLAGS
#define MF_CXX_FLAGS ""
#endif
#ifndef MF_BUILD_TYPE
#define MF_BUILD_TYPE ""
#endif
#ifndef MF_CXX_COMPILER_ID
#define MF_CXX_COMPILER_ID ""
#endif

namespace mf::cli {

namespace {

namespace fs = std::filesystem;
using ojson = nlohmann::ordered_json;
using train::RunDirectory;
using train::RunFile;
using train::TrainSession;
using train::UpdateLog;

constexpr int kHaltExitCode = 75;  // --halt-after-episode (tests): a simulated kill

// SIGINT / SIGTERM: the handler only records the signal; the schedule loop looks at it between
// schedule episodes, checkpoints and exits with 128 + signal (130 / 143: "interrupted"); the
// final evaluation looks at it between its schedule episodes and exits the same way.
volatile std::sig_atomic_t g_stop_signal = 0;

extern "C" void record_stop_signal(int sig) {
  g_stop_signal = sig;
}

// Installs the handler for the life of a training process. SA_RESETHAND: a second signal has
// the default effect (the process ends at once; --resume continues from the last checkpoint).
class StopSignals {
 public:
  StopSignals() {
    g_stop_signal = 0;
    struct sigaction sa {};
    sa.sa_handler = record_stop_signal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = SA_RESTART | SA_RESETHAND;
    ::sigaction(SIGINT, &sa, &old_int_);
    ::sigaction(SIGTERM, &sa, &old_term_);
  }
  ~StopSignals() {
    ::sigaction(SIGINT, &old_int_, nullptr);
    ::sigaction(SIGTERM, &old_term_, nullptr);
  }
  StopSignals(const StopSignals&) = delete;
  StopSignals& operator=(const StopSignals&) = delete;
  static int pending() { return static_cast<int>(g_stop_signal); }

 private:
  struct sigaction old_int_ {};
  struct sigaction old_term_ {};
};

struct TrainArgs {
  std::shared_ptr<PipelineArgs> pipeline = std::make_shared<PipelineArgs>();
  std::string out;
  std::string resume;
  std::vector<std::string> swap_at;
  int64_t checkpoint_every = 0;
  int64_t halt_after = -1;
  bool quiet = false;
  bool no_eval = false;
  bool force = false;
  double rank_timeout_s = 60;  // data-parallel training: the longest wait for a peer rank
};

struct Swap {
  int64_t episode = 0;
  std::string plugin;
};

[[noreturn]] void fail(const std::string& message, int code = 1) {
  std::cerr << "error: " << message << "\n";
  throw Exit{code};
}

void check(const Status& s, const std::string& context = "") {
  if (!s.ok()) fail(context.empty() ? s.message() : context + ": " + s.message());
}

// "%.17g": doubles round-trip exactly, so the text of two runs compares their numbers.
void append_number(std::string& out, double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", v);
  out += b;
}

Result<std::vector<Swap>> parse_swaps(const std::vector<std::string>& texts) {
  std::vector<Swap> swaps;
  for (const std::string& t : texts) {
    const size_t eq = t.find('=');
    Swap s;
    if (eq == std::string::npos || eq == 0 || eq + 1 == t.size())
      return Status::error("--swap-at '" + t + "' must be EPISODE=PLUGIN (e.g. 500=mappo)");
    const std::string ep = t.substr(0, eq);
    char* end = nullptr;
    errno = 0;
    const long long v = std::strtoll(ep.c_str(), &end, 10);
    if (end == ep.c_str() || *end != '\0' || errno != 0)
      return Status::error("--swap-at '" + t + "': EPISODE '" + ep +
                           "' is not an integer (schedule episodes, the `episode` column)");
    s.episode = v;
    s.plugin = t.substr(eq + 1);
    swaps.push_back(s);
  }
  std::stable_sort(swaps.begin(), swaps.end(),
                   [](const Swap& a, const Swap& b) { return a.episode < b.episode; });
  for (size_t i = 1; i < swaps.size(); ++i)
    if (swaps[i].episode == swaps[i - 1].episode)
      return Status::error("--swap-at: two swaps at episode " + std::to_string(swaps[i].episode));
  return swaps;
}

ojson swaps_json(const std::vector<Swap>& swaps) {
  ojson a = ojson::array();
  for (const Swap& s : swaps) a.push_back({{"episode", s.episode}, {"plugin", s.plugin}});
  return a;
}

std::string cpu_model() {
  std::ifstream f("/proc/cpuinfo");
  std::string line;
  while (std::getline(f, line)) {
    if (line.rfind("model name", 0) == 0) {
      const size_t c = line.find(':');
      if (c != std::string::npos) {
        size_t b = c + 1;
        while (b < line.size() && line[b] == ' ') ++b;
        return line.substr(b);
      }
    }
  }
  return "unknown";
}

ojson manifest_json(int threads) {
  ojson m;
  m["marlflow_revision"] = MF_GIT_REVISION;
  m["dirty"] = MF_GIT_DIRTY != 0;
  m["compiler"] = MF_CXX_COMPILER_ID;
  m["compiler_version"] = __VERSION__;
  m["cxx_flags"] = MF_CXX_FLAGS;
  m["build_type"] = MF_BUILD_TYPE;
  m["cpu_model"] = cpu_model();
  m["simd_target"] = nn::simd::target();  // the kernels' target: same bits on every one
  m["simd_available"] = nn::simd::available();
  m["hardware_threads"] = static_cast<int64_t>(::sysconf(_SC_NPROCESSORS_ONLN));
  m["threads"] = threads;
  m["ranks"] = dist::world().size;  // data-parallel training: the processes of the job
  char host[256] = {0};
  if (::gethostname(host, sizeof host - 1) != 0) host[0] = '\0';
  m["hostname"] = std::string(host);
  return m;
}

double peak_rss_mb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_maxrss) / 1024.0;  // ru_maxrss is in KiB on Linux
}

// The first EpisodeReporter resource of the runtime (the episode log), or nullptr.
EpisodeReporter* find_reporter(Runtime& rt) {
  for (const auto& rs : rt.pipeline().resources)
    if (auto* r = interface_cast<EpisodeReporter>(rt.resource(rs.name))) return r;
  return nullptr;
}

std::string csv_header(const EpisodeReporter& r) {
  std::string h;
  for (size_t i = 0; i < r.columns().size(); ++i) {
    if (i) h += ',';
    h += r.columns()[i];
  }
  return h + "\n";
}

// Means of every value column over the last 10% of metrics.csv's rows (at least one row).
// Two streaming passes (count, then sum the tail): a 10^7-step run's csv is ~70 MB, which must
// not be held in memory at once.
ojson tail_means(const std::string& csv_path, int64_t* rows_used) {
  std::ifstream f(csv_path);
  std::string header;
  std::getline(f, header);
  const std::streampos body = f.tellg();
  std::vector<std::string> cols;
  {
    std::stringstream hs(header);
    std::string c;
    while (std::getline(hs, c, ',')) cols.push_back(c);
  }
  std::string line;
  int64_t n = 0;
  while (std::getline(f, line))
    if (!line.empty()) ++n;
  const int64_t take = n == 0 ? 0 : std::max<int64_t>(1, (n + 9) / 10);
  f.clear();
  f.seekg(body);
  std::vector<double> sum(cols.size(), 0.0);
  for (int64_t i = 0; i < n && std::getline(f, line);) {
    if (line.empty()) continue;
    if (i++ < n - take) continue;
    const char* p = line.c_str();
    for (size_t c = 0; c < cols.size(); ++c) {
      char* end = nullptr;
      sum[c] += std::strtod(p, &end);
      p = *end == ',' ? end + 1 : end;
    }
  }
  *rows_used = take;
  ojson m = ojson::object();
  for (size_t c = 0; c < cols.size(); ++c) {
    if (cols[c] == "episode" || cols[c] == "env") continue;
    m[cols[c]] = take ? sum[c] / static_cast<double>(take) : 0.0;
  }
  return m;
}

class Progress {
 public:
  // `ranks`: the processes of a data-parallel job, each stepping as many envs as this one.
  Progress(bool quiet, const TrainSession& s, int ranks = 1)
      : quiet_(quiet),
        ranks_(ranks),
        tty_(::isatty(2) != 0),
        start_episode_(s.next_episode()),
        start_secs_(s.train_seconds()) {}
  // After a schedule episode; `log` holds that episode's rows.
  void update(const TrainSession& s, const EpisodeReporter* log, bool last) {
    if (quiet_) return;
    const auto now = std::chrono::steady_clock::now();
    // Plain lines every ~5 s off a terminal; the rewritten line at most ~10 times a second.
    if (!last && printed_ &&
        now - last_print_ < (tty_ ? std::chrono::milliseconds(100) : std::chrono::seconds(5)))
      return;
    last_print_ = now;
    const int64_t env_steps = s.counters().env_steps * ranks_;
    const double secs = s.train_seconds();
    const double sps = secs > 0 ? static_cast<double>(env_steps) / secs : 0.0;
    const int64_t k = s.next_episode(), total = s.total_episodes();
    const double here = static_cast<double>(k - start_episode_);
    const double eta =
        here > 0 ? (secs - start_secs_) / here * static_cast<double>(total - k) : 0.0;
    double ret = NAN, cov = NAN;
    if (log && log->num_rows() > 0) {
      const int ri = col(*log, "raw_return"), ci = col(*log, "landmarks_covered");
      double sr = 0, sc = 0;
      for (int64_t i = 0; i < log->num_rows(); ++i) {
        if (ri >= 0) sr += log->row(i)[ri];
        if (ci >= 0) sc += log->row(i)[ci];
      }
      const double n = static_cast<double>(log->num_rows());
      if (ri >= 0) ret = sr / n;
      if (ci >= 0) cov = sc / n;
    }
    char line[256];
    std::snprintf(line, sizeof line,
                  "episode %lld/%lld  env steps %lld  %.0f steps/s  ETA %.0f s  raw_return %.3f  "
                  "landmarks_covered %.3f",
                  static_cast<long long>(k), static_cast<long long>(total),
                  static_cast<long long>(env_steps), sps, eta, ret, cov);
    if (tty_)
      std::fprintf(stderr, "\r%s\033[K%s", line, last ? "\n" : "");
    else
      std::fprintf(stderr, "%s\n", line);
    std::fflush(stderr);
    printed_ = true;
  }
  // Ends a rewritten line before other output.
  void interrupt() {
    if (tty_ && printed_ && !quiet_) std::fprintf(stderr, "\n");
  }

 private:
  static int col(const EpisodeReporter& r, const std::string& name) {
    for (size_t i = 0; i < r.columns().size(); ++i)
      if (r.columns()[i] == name) return static_cast<int>(i);
    return -1;
  }
  bool quiet_;
  int64_t ranks_;
  bool tty_;
  bool printed_ = false;
  int64_t start_episode_;
  double start_secs_;
  std::chrono::steady_clock::time_point last_print_{};
};

LoadResult load_with(const std::string& file, std::optional<uint64_t> seed,
                     const std::vector<std::string>& sets) {
  PipelineArgs a;
  a.file = file;
  a.seed = seed;
  a.sets = sets;  // threads stay out of the pipeline: they go to the session (same hash)
  return load_pipeline(a);
}

Result<std::shared_ptr<const Pipeline>> load_json_pipeline(const nlohmann::json& j,
                                                           const std::string& label) {
  LoadResult r = load_pipeline_json(j, registry(), load_options(), label, ".");
  if (!r.ok()) return Status::error(label + ":\n" + format_diagnostics(r.diagnostics));
  return r.pipeline;
}

// The one plugin a swap replaces.
Result<std::string> current_plugin(const std::vector<std::string>& plugins) {
  if (plugins.size() != 1) {
    std::string list;
    for (const auto& p : plugins) list += (list.empty() ? "" : ", ") + p;
    return Status::error(
        "--swap-at needs a pipeline with exactly one plugin to replace; it lists " +
        std::to_string(plugins.size()) + (list.empty() ? "" : " (" + list + ")"));
  }
  return plugins.front();
}

// What a run starts from: its pipeline, the run.json record, the swaps and the thread count.
struct RunStart {
  std::optional<RunDirectory> dir;  // set when resuming; a new run's by make_run_directory
  ojson run;
  std::vector<Swap> swaps;
  std::optional<int> threads;
  std::shared_ptr<const Pipeline> pipeline;
  // Data-parallel training: this rank's pipeline (its block of the envs) and the job's ranks.
  std::shared_ptr<const Pipeline> rank_pipeline;
  std::shared_ptr<Collective> collective;
};

// Data-parallel training (mpirun -np R marlflow train): this rank's pipeline (`file` with `sets`
// and its block of the envs) and the job's collective. Refusals come before anything is written.
void join_ranks(const TrainArgs& args, RunStart& rs, const std::string& file,
                std::vector<std::string> sets) {
  const dist::World& w = dist::world();
  if (w.size == 1) return;
  if (!rs.swaps.empty())
    fail("--swap-at: data-parallel training (" + std::to_string(w.size) +
         " MPI ranks) does not hot-swap plugins; train as one process");
  auto shard = train::rank_sets(*rs.pipeline, w.rank, w.size);
  if (!shard.ok()) fail(shard.status().message());
  sets.insert(sets.end(), shard.value().begin(), shard.value().end());
  LoadResult r = load_with(file, rs.pipeline->seed, sets);
  if (!r.ok()) fail("the pipeline of rank " + std::to_string(w.rank) + " (its envs) does not load");
  rs.rank_pipeline = r.pipeline;
  auto c = dist::collective(
      std::chrono::milliseconds(static_cast<int64_t>(args.rank_timeout_s * 1000.0)));
  if (!c.ok()) fail(c.status().message());
  rs.collective = c.value();
}

// The marlflow revision manifest.json records ("" when it is missing or unreadable).
std::string recorded_revision(const std::string& manifest_file) {
  std::ifstream in(manifest_file);
  const ojson m = ojson::parse(in, nullptr, /*allow_exceptions=*/false);
  return m.is_object() && m.contains("marlflow_revision") && m["marlflow_revision"].is_string()
             ? m["marlflow_revision"].get<std::string>()
             : "";
}

// --resume RUN_DIR: the recorded pipeline, seed, --set and --swap-at, checked against run.json.
RunStart reopen_run(const TrainArgs& args) {
  RunStart rs;
  rs.threads = args.pipeline->threads;
  auto opened = RunDirectory::open(args.resume);
  if (!opened.ok()) fail(opened.status().message());
  const RunDirectory& dir = rs.dir.emplace(std::move(opened).value());
  const std::string pipeline_file = dir.file(RunFile::kPipeline);
  if (!args.pipeline->file.empty())
    fail("--resume takes the pipeline from " + pipeline_file + "; drop PIPELINE");
  if (!args.swap_at.empty() || !args.pipeline->sets.empty() || args.pipeline->seed)
    fail("--resume re-applies the recorded seed, --set and --swap-at of " +
         dir.file(RunFile::kRun) + "; do not pass them again");
  auto recorded = dir.read_run();
  if (!recorded.ok()) fail(recorded.status().message());
  rs.run = std::move(recorded).value();
  const ojson& run = rs.run;
  std::vector<std::string> sets = run.value("sets", std::vector<std::string>{});
  LoadResult r = load_with(pipeline_file, run.at("seed").get<uint64_t>(), sets);
  if (!r.ok()) fail("cannot reload " + pipeline_file);
  rs.pipeline = r.pipeline;
  if (train::pipeline_hash(rs.pipeline->canonical) != run.value("pipeline_hash", "")) {
    // The hash covers the canonical pipeline, every default filled in, so an unedited file made
    // by a build whose operators have other parameters or defaults fails it too: say which.
    const std::string made_by = recorded_revision(dir.file(RunFile::kManifest));
    const std::string why =
        made_by.empty() || made_by == MF_GIT_REVISION
            ? " (edited?)"
            : ": edited, or the run was made by marlflow " + made_by + " and this is " +
                  MF_GIT_REVISION +
                  ", whose operators' parameters or defaults may differ (the hash covers every "
                  "default); resume it with the build that made it";
    fail(pipeline_file + " does not match the hash recorded in " + dir.file(RunFile::kRun) + why);
  }
  if (!rs.threads && run.contains("threads") && run["threads"].is_number_integer())
    rs.threads = run["threads"].get<int>();
  for (const auto& s : run.value("swap_at", ojson::array()))
    rs.swaps.push_back(Swap{s.at("episode").get<int64_t>(), s.at("plugin").get<std::string>()});
  join_ranks(args, rs, pipeline_file, sets);
  return rs;
}

// A new run: PIPELINE with --seed/--set, the --swap-at list parsed.
RunStart start_run(const TrainArgs& args) {
  RunStart rs;
  rs.threads = args.pipeline->threads;
  if (args.pipeline->file.empty()) fail("PIPELINE is required (or --resume RUN_DIR)");
  auto parsed = parse_swaps(args.swap_at);
  if (!parsed.ok()) fail(parsed.status().message());
  rs.swaps = parsed.value();
  LoadResult r = load_with(args.pipeline->file, args.pipeline->seed, args.pipeline->sets);
  if (!r.ok()) throw Exit{1};
  rs.pipeline = r.pipeline;
  join_ranks(args, rs, args.pipeline->file, args.pipeline->sets);
  return rs;
}

// Checkpoints every K schedule episodes: --checkpoint-every, else as recorded in run.json on a
// resume, else episodes / 10.
int64_t checkpoint_every(const TrainArgs& args, const RunStart& rs) {
  int64_t every =
      args.resume.empty() ? args.checkpoint_every : rs.run.value("checkpoint_every", int64_t{0});
  if (!args.resume.empty() && args.checkpoint_every > 0) every = args.checkpoint_every;
  return every <= 0 ? std::max<int64_t>(1, rs.pipeline->schedule.episodes / 10) : every;
}

// Swap planning, before anything is written: each swap's episode range and plugin (loaded), then
// the pipeline that runs after the swaps (pipeline_final.json), validated. Returns that pipeline.
std::shared_ptr<const Pipeline> plan_swaps(const std::shared_ptr<const Pipeline>& pipeline,
                                           const std::vector<Swap>& swaps, PluginLoader& loader) {
  const int64_t total = pipeline->schedule.episodes;
  std::vector<std::string> plugins = pipeline->plugins;
  for (const Swap& s : swaps) {
    if (s.episode < 1 || s.episode > total - 1)
      fail("--swap-at " + std::to_string(s.episode) + "=" + s.plugin +
           ": EPISODE counts schedule episodes (the `episode` column of metrics.csv) and must be "
           "in [1, " +
           std::to_string(total - 1) + "] for this pipeline's " + std::to_string(total) +
           " episodes");
    auto from = current_plugin(plugins);
    if (!from.ok()) fail(from.status().message());
    if (from.value() == s.plugin)
      fail("--swap-at " + std::to_string(s.episode) + "=" + s.plugin + ": the run already uses " +
           s.plugin);
    auto loaded = loader.load(s.plugin);
    if (!loaded.ok())
      fail("--swap-at " + std::to_string(s.episode) + "=" + s.plugin +
           ": unknown plugin: " + loaded.status().message());
    plugins = {s.plugin};
  }
  if (swaps.empty()) return pipeline;
  nlohmann::json final_json = pipeline->canonical;
  std::string from = pipeline->plugins.front();
  for (const Swap& s : swaps) {
    final_json = train::rename_plugin(final_json, from, s.plugin, &registry());
    from = s.plugin;
  }
  auto fp = load_json_pipeline(final_json, RunDirectory::name(RunFile::kFinalPipeline));
  if (!fp.ok()) fail("the pipeline after --swap-at does not validate: " + fp.status().message());
  return fp.value();
}

// A new run's directory (--out, else runs/<name>-s<seed>-<UTC>): refuses a non-empty one unless
// --force (which removes only the run directory's own entries); writes pipeline.json and run.json.
void make_run_directory(const TrainArgs& args, const std::string& hash, RunStart& rs) {
  const Pipeline& pipeline = *rs.pipeline;
  auto made = RunDirectory::create(
      args.out.empty() ? RunDirectory::default_path(pipeline.name, pipeline.seed) : args.out,
      args.force, hash);
  if (!made.ok()) fail("--out " + made.status().message());
  const RunDirectory& dir = rs.dir.emplace(std::move(made).value());
  ojson& run = rs.run;
  run = ojson::object();
  run["version"] = RunDirectory::kRunFormatVersion;
  run["file"] = args.pipeline->file;
  run["pipeline"] = pipeline.name;
  run["pipeline_hash"] = hash;
  run["seed"] = pipeline.seed;
  run["threads"] = rs.threads ? ojson(*rs.threads) : ojson(nullptr);
  run["sets"] = args.pipeline->sets;
  run["swap_at"] = swaps_json(rs.swaps);
  run["checkpoint_every"] = args.checkpoint_every;
  check(dir.write_json(RunFile::kPipeline, ojson(pipeline.canonical)));
  check(dir.write_json(RunFile::kRun, run));
}

// metrics.csv (and losses.csv), appended to and flushed after every episode; its byte count goes
// into each checkpoint so that a resumed run cuts off the rows written after that checkpoint.
class MetricsCsv {
 public:
  MetricsCsv(std::string path, int64_t bytes) : path_(std::move(path)), bytes_(bytes) {
    file_ = std::fopen(path_.c_str(), bytes_ > 0 ? "ab" : "wb");
    if (file_ == nullptr) fail("cannot write '" + path_ + "': " + std::strerror(errno));
  }
  ~MetricsCsv() { close(); }
  MetricsCsv(const MetricsCsv&) = delete;
  MetricsCsv& operator=(const MetricsCsv&) = delete;
  void write(const std::string& text) {
    if (text.empty()) return;
    errno = 0;
    if (std::fwrite(text.data(), 1, text.size(), file_) != text.size() || std::fflush(file_) != 0)
      fail("failed writing '" + path_ +
           "': " + (errno != 0 ? std::strerror(errno) : "short write") +
           "; the run stays resumable from its last checkpoint (--resume)");
    bytes_ += static_cast<int64_t>(text.size());
  }
  // The rows of `log` (one episode's), as CSV lines.
  void write_rows(const EpisodeReporter& log) {
    text_.clear();
    for (int64_t i = 0; i < log.num_rows(); ++i) {
      const double* row = log.row(i);
      for (size_t c = 0; c < log.columns().size(); ++c) {
        if (c) text_ += ',';
        append_number(text_, row[c]);
      }
      text_ += '\n';
    }
    write(text_);
  }
  void close() {
    if (file_ != nullptr) std::fclose(file_);
    file_ = nullptr;
  }
  int64_t bytes() const { return bytes_; }

 private:
  std::string path_;
  int64_t bytes_;
  FILE* file_ = nullptr;
  std::string text_;  // reused across episodes
};

std::string losses_header(const UpdateLog& log) {
  std::string h = "episode";
  for (const std::string& c : log.columns()) h += "," + c;
  return h + "\n";
}

// losses.csv: `episode`, then the columns of the update graphs' metrics (UpdateLog); one row
// after each schedule episode that runs an update graph, numbers as in metrics.csv, an empty
// field for a column whose graph did not run in that episode. Appended, flushed and cut back
// on resume like metrics.csv.
class LossesCsv {
 public:
  LossesCsv(std::string path, int64_t bytes, const UpdateLog& log)
      : csv_(std::move(path), bytes), log_(log) {
    if (csv_.bytes() == 0) csv_.write(losses_header(log_));
  }
  // After schedule episode `episode` ran (the session's next_episode() - 1).
  void write_row(const TrainSession& session, int64_t episode) {
    if (!log_.has_row(episode)) return;
    log_.read(session, episode, values_, present_);
    text_.clear();
    append_number(text_, static_cast<double>(episode));
    for (size_t c = 0; c < values_.size(); ++c) {
      text_ += ',';
      if (present_[c]) append_number(text_, values_[c]);
    }
    text_ += '\n';
    csv_.write(text_);
  }
  void close() { csv_.close(); }
  int64_t bytes() const { return csv_.bytes(); }

 private:
  MetricsCsv csv_;
  const UpdateLog& log_;
  std::vector<double> values_;  // reused across episodes
  std::vector<uint8_t> present_;
  std::string text_;
};

// Resume of a run whose checkpoint predates losses.csv (no run.losses_csv_bytes): losses.csv is
// cut to its header and the rows of episodes before `episode`; returns its length. A missing
// file, or one with another header, is written again from its header (the earlier rows are then
// missing, with a warning).
int64_t cut_losses_before(const std::string& path, const std::string& header, int64_t episode) {
  std::ifstream f(path, std::ios::binary);
  std::string line;
  const bool same = f && std::getline(f, line) && !f.eof() && line + "\n" == header;
  if (!same) {
    if (episode > 0)
      std::cerr << "warning: " << path << (f ? " has another header" : " is missing")
                << "; it is written again from its header and holds the rows from episode "
                << episode << " on\n";
    return 0;
  }
  int64_t keep = static_cast<int64_t>(header.size());
  while (std::getline(f, line) && !f.eof()) {  // complete lines only
    char* end = nullptr;
    const long long ep = std::strtoll(line.c_str(), &end, 10);
    if (end == line.c_str() || *end != ',' || ep >= episode) break;
    keep += static_cast<int64_t>(line.size()) + 1;
  }
  f.close();
  fs::resize_file(path, static_cast<uintmax_t>(keep));
  return keep;
}

// Where a resumed run continues: the lengths of metrics.csv and losses.csv it keeps (0: written
// again from the header).
struct ResumePoint {
  int64_t metrics_bytes = 0;
  int64_t losses_bytes = 0;
};

// One training process of a run: the session, the swaps still to come, the episode log.
class TrainRun {
 public:
  TrainRun(const TrainArgs& args, RunStart& rs, std::shared_ptr<const Pipeline> final_pipeline,
           std::chrono::steady_clock::time_point wall0)
      : args_(args), rs_(rs), dir_(*rs.dir), final_(std::move(final_pipeline)), wall0_(wall0) {
    const Pipeline& pipeline = *rs.pipeline;
    train::SessionOptions so;
    so.threads = rs.threads;
    so.collective = rs.collective;
    auto made = TrainSession::create(rs.rank_pipeline ? rs.rank_pipeline : rs.pipeline, so);
    if (!made.ok()) fail(made.status().message());
    session_ = std::move(made.value());
    if (rs.collective) exchange_.emplace(rs.collective, *session_);
    check(dir_.write_json(RunFile::kManifest, manifest_json(session_->runtime().threads())));
    local_log_ = find_reporter(session_->runtime());
    if (local_log_ == nullptr) fail("pipeline '" + pipeline.name + "' has no episode log resource");
    log_ = exchange_ ? &job_log_ : local_log_;
    update_log_.emplace(*session_);
    current_ = pipeline.plugins.size() == 1 ? pipeline.plugins.front() : "";
    every_ = checkpoint_every(args, rs);
  }

  // Resume: the newest usable checkpoint (falling back past a missing, corrupt or non-finite
  // one, or one metrics.csv or losses.csv is shorter than), the swaps before it, its state,
  // metrics.csv and losses.csv cut to its lengths. Orphan temp files of a killed write go first.
  // Returns the byte counts to continue from (0: write from the start). In a data-parallel job
  // the other ranks then load the same checkpoint (train_other_rank).
  ResumePoint resume_from_checkpoint() {
    const ResumePoint at = resume_here();
    if (exchange_) exchange_->allgather(resumed_from_);
    return at;
  }

 private:
  ResumePoint resume_here() {
    for (const std::string& f : dir_.remove_orphan_temp_files())
      std::cerr << "removed " << f << " (the temp file of a write that was killed)\n";
    const std::string csv_path = dir_.file(RunFile::kMetrics);
    const std::string losses_path = dir_.file(RunFile::kLosses);
    const bool losses = !update_log_->empty();
    const auto latest = dir_.latest_checkpoint();
    const std::vector<std::string> files = dir_.checkpoint_files();
    std::vector<std::string> skipped;  // "<file>: <why>"
    if (!latest.ok() && fs::exists(fs::path(dir_.path()) / "checkpoints" / "LATEST"))
      skipped.push_back(latest.status().message());
    std::string chosen;
    StateDict state;
    ResumePoint at_bytes;
    std::optional<int64_t> losses_bytes;  // unset: a checkpoint from before losses.csv
    auto shorter = [](const std::string& path, int64_t need) {
      std::error_code ec;
      const auto have = fs::file_size(path, ec);
      return ec || static_cast<int64_t>(have) < need;
    };
    for (const std::string& f : files) {
      auto read = train::read_checkpoint(f);
      if (!read.ok()) {
        skipped.push_back(read.status().message());
        continue;
      }
      const auto& ints = read.value().ints;
      const auto it = ints.find("run.metrics_csv_bytes");
      const int64_t need = it == ints.end() ? 0 : it->second;
      const auto lt = ints.find("run.losses_csv_bytes");
      std::string short_file;
      if (shorter(csv_path, need)) short_file = csv_path;
      if (losses && lt != ints.end() && shorter(losses_path, lt->second)) short_file = losses_path;
      if (!short_file.empty()) {
        const int64_t n = short_file == csv_path ? need : lt->second;
        skipped.push_back("checkpoint '" + f + "': " + short_file +
                          " is shorter than it records (" + std::to_string(n) + " bytes)");
        continue;
      }
      chosen = f;
      at_bytes.metrics_bytes = need;
      if (lt != ints.end()) losses_bytes = lt->second;
      state = std::move(read).value();
      break;
    }
    for (const std::string& why : skipped) std::cerr << "warning: " << why << "\n";
    if (chosen.empty() && !files.empty())
      fail("no usable checkpoint in " + dir_.path() + "/checkpoints (every one is refused " +
           "above); start over with --force");
    const bool had_dir = fs::is_directory(fs::path(dir_.path()) / "checkpoints");
    check(dir_.ensure_checkpoints_dir());
    if (chosen.empty()) {
      if (!had_dir || !skipped.empty() || !args_.quiet)
        std::cerr << (had_dir ? "" : "warning: ") << "resuming " << dir_.path() << ": no checkpoint"
                  << (had_dir ? " yet" : " (checkpoints/ was missing)")
                  << ", starting from episode 0 (metrics.csv is written again from its header)\n";
      return ResumePoint{};
    }
    const auto ne = state.ints.find("session.next_episode");
    const int64_t at = ne == state.ints.end() ? 0 : ne->second;
    // Swaps that happened before the checkpoint: create, swap, then load the state.
    while (next_swap_ < rs_.swaps.size() && rs_.swaps[next_swap_].episode < at)
      apply_swap(rs_.swaps[next_swap_++], false);
    StateDict extra;
    if (exchange_) {  // the job's state: this rank's envs of it
      auto part = exchange_->rank_state(*session_, state);
      check(part.status(), "checkpoint '" + chosen + "'");
      state = std::move(part).value();
    }
    check(session_->load_state(state, &extra), "checkpoint '" + chosen + "'");
    resumed_from_ = chosen;
    wall_before_ = extra.scalars.count("wall_seconds") ? extra.scalars.at("wall_seconds") : 0.0;
    // Only rows written after the chosen checkpoint are cut, never rows it covers.
    fs::resize_file(csv_path, static_cast<uintmax_t>(at_bytes.metrics_bytes));
    if (losses && losses_bytes) {
      if (*losses_bytes > 0) fs::resize_file(losses_path, static_cast<uintmax_t>(*losses_bytes));
      at_bytes.losses_bytes = *losses_bytes;
    } else if (losses) {
      at_bytes.losses_bytes = cut_losses_before(losses_path, losses_header(*update_log_), at);
    }
    if (!skipped.empty())
      std::cerr << "falling back to " << chosen << " (episode " << at << "), the newest valid "
                << "checkpoint\n";
    else if (!args_.quiet)
      std::cerr << "resuming " << dir_.path() << " from " << chosen << " (episode " << at << "/"
                << rs_.pipeline->schedule.episodes << ")\n";
    if (!latest.ok() || latest.value() != chosen) check(dir_.commit_checkpoint(chosen));
    return at_bytes;
  }

 public:
  // The episodes left: swaps at their episodes, metrics.csv and losses.csv rows, progress,
  // checkpoints.
  void train(const ResumePoint& from) {
    MetricsCsv csv(dir_.file(RunFile::kMetrics), from.metrics_bytes);
    if (csv.bytes() == 0) csv.write(csv_header(*local_log_));  // the job log's columns too
    std::optional<LossesCsv> losses;
    if (!update_log_->empty())
      losses.emplace(dir_.file(RunFile::kLosses), from.losses_bytes, *update_log_);
    auto close = [&] {
      csv.close();
      if (losses) losses->close();
    };
    auto checkpoint_now = [&] {
      checkpoint(csv.bytes(), losses ? std::optional<int64_t>(losses->bytes()) : std::nullopt);
    };
    log_->clear();
    local_log_->clear();
    TrainSession& session = *session_;
    Progress progress(args_.quiet, session, exchange_ ? exchange_->ranks() : 1);
    while (!session.done()) {
      if (next_swap_ < rs_.swaps.size() &&
          rs_.swaps[next_swap_].episode == session.next_episode()) {
        progress.interrupt();
        apply_swap(rs_.swaps[next_swap_++], true);
      }
      if (Status st = session.run_episode(); !st.ok()) {
        // E.g. a numerical fault: nothing of this episode is written, the checkpoints stay.
        close();
        progress.interrupt();
        auto latest = dir_.latest_checkpoint();
        fail(st.message() + (latest.ok()
                                 ? "\nthe last good checkpoint, " + latest.value() + ", is kept"
                                 : "\nno checkpoint was written yet"));
      }
      bool stop = StopSignals::pending() != 0;
      if (exchange_) {  // every rank's rows of the episode; a signal at any rank stops all
        stop = exchange_->merge_logs(*local_log_, stop, job_log_);
        local_log_->clear();
      }
      csv.write_rows(*log_);
      if (losses) losses->write_row(session, session.next_episode() - 1);
      progress.update(session, log_, session.done());
      log_->clear();
      if (args_.halt_after >= 0 && session.next_episode() == args_.halt_after) {
        close();
        progress.interrupt();
        std::cerr << "halted after episode " << args_.halt_after << " (--halt-after-episode)\n";
        dist::release_peers();  // every rank halts here
        throw Exit{kHaltExitCode};
      }
      const bool due = session.next_episode() % every_ == 0 || session.done();
      if (due) checkpoint_now();
      if (stop) {
        if (!due) checkpoint_now();
        close();
        progress.interrupt();
        stop_interrupted();
      }
    }
    // A signal during the last episode: its checkpoint is written, the final evaluation is not.
    // (In a data-parallel job the loop has acted on it already, with every rank; a later one
    // stops the evaluation, after the ranks' last exchange.)
    if (!exchange_ && StopSignals::pending() != 0) stop_interrupted();
  }

  // summary.json (and eval.csv through the final evaluation).
  void write_summary(const std::string& hash) {
    const Pipeline& pipeline = *rs_.pipeline;
    TrainSession& session = *session_;
    const train::Counters c =
        exchange_ ? exchange_->job_counters(session.counters()) : session.counters();
    ojson summary;
    summary["pipeline"] = pipeline.name;
    summary["pipeline_hash"] = hash;
    if (!rs_.swaps.empty()) summary["final_plugin"] = current_;
    summary["seed"] = pipeline.seed;
    summary["threads"] = session.runtime().threads();
    summary["ranks"] = exchange_ ? exchange_->ranks() : 1;
    summary["schedule_episodes"] = session.next_episode();
    summary["episodes"] = c.episodes;
    summary["env_steps"] = c.env_steps;
    summary["agent_steps"] = c.agent_steps;
    summary["gradient_steps"] = c.gradient_steps;
    summary["train_s"] = session.train_seconds();
    summary["env_steps_per_s"] = session.train_seconds() > 0
                                     ? static_cast<double>(c.env_steps) / session.train_seconds()
                                     : 0.0;
    int64_t tail_rows = 0;
    ojson tail = tail_means(dir_.file(RunFile::kMetrics), &tail_rows);
    summary["train_tail"] = {{"rows", tail_rows}, {"means", tail}};
    summary["eval"] = final_evaluation();
    summary["peak_rss_mb"] = peak_rss_mb();
    summary["wall_s"] = wall_seconds();
    check(dir_.write_json(RunFile::kSummary, summary));
  }

 private:
  void apply_swap(const Swap& s, bool print) {
    auto lines = train::swap_plugin(*session_, PluginLoader::global(), current_, s.plugin);
    if (!lines.ok()) fail(lines.status().message());
    if (print) {
      std::cerr << "swap at episode " << s.episode << ": " << current_ << " -> " << s.plugin
                << "\n";
      for (const auto& l : lines.value()) std::cerr << "  " << l.text() << "\n";
    }
    current_ = s.plugin;
    update_log_->rebind(*session_);  // losses.csv keeps its columns
    // The log is not a plugin's, but look again (no swaps in data-parallel training).
    log_ = local_log_ = find_reporter(session_->runtime());
    if (log_ == nullptr) fail("the episode log is gone after the swap to " + s.plugin);
    // Written at the first swap, so `marlflow eval` on a later checkpoint of an unfinished run
    // finds what ran.
    check(dir_.write_json(RunFile::kFinalPipeline, ojson(final_->canonical)));
  }

  [[noreturn]] void stop_interrupted() {
    // In a data-parallel job the signal may have reached another rank only.
    const int sig = StopSignals::pending() != 0 ? StopSignals::pending() : SIGTERM;
    dist::release_peers();  // every rank stops after this episode
    std::cerr << "interrupted by " << (sig == SIGINT ? "SIGINT" : "SIGTERM")
              << " after schedule episode " << session_->next_episode() << "/"
              << session_->total_episodes() << ": checkpoint "
              << dir_.checkpoint_path(session_->next_episode())
              << " written; continue with: marlflow train --resume " << dir_.path() << "\n";
    throw Exit{128 + sig};
  }

  // Training is complete and checkpointed; eval.csv and summary.json are not written, so that
  // --resume (which trains nothing more) runs the whole evaluation again.
  [[noreturn]] void stop_interrupted_in_evaluation() {
    const int sig = StopSignals::pending();
    std::cerr << "interrupted by " << (sig == SIGINT ? "SIGINT" : "SIGTERM")
              << " during the final evaluation: training is complete (checkpoint "
              << dir_.checkpoint_path(session_->next_episode())
              << "), no eval.csv or summary.json was written; evaluate with: marlflow train "
                 "--resume "
              << dir_.path() << "\n";
    throw Exit{128 + sig};
  }

  // `losses_bytes`: losses.csv's length, when the run writes one.
  void checkpoint(int64_t csv_bytes, std::optional<int64_t> losses_bytes) {
    StateDict extra;
    extra.ints["metrics_csv_bytes"] = csv_bytes;
    if (losses_bytes) extra.ints["losses_csv_bytes"] = *losses_bytes;
    extra.scalars["wall_seconds"] = wall_seconds();
    const std::string path = dir_.checkpoint_path(session_->next_episode());
    if (exchange_) {  // the job's state, with every rank's envs
      auto job = exchange_->job_state(*session_, &extra);
      check(job.status(), "checkpoint " + path);
      check(train::write_checkpoint(path, job.value()));
    } else {
      check(session_->save_checkpoint(path, &extra));
    }
    check(dir_.commit_checkpoint(path));
  }

  // The final evaluation (eval.csv, the summary's "eval"); null when skipped.
  ojson final_evaluation() {
    if (args_.no_eval) return nullptr;
    if (!final_->evaluation.present) {
      if (!args_.quiet) std::cerr << "no \"evaluation\" section: skipping the final evaluation\n";
      return nullptr;
    }
    train::EvalOptions eo;
    eo.threads = session_->runtime().threads();
    eo.load_plugin = plugin_loader();
    eo.stop = [] { return StopSignals::pending() != 0; };
    auto ev = train::Evaluator::create(*final_, registry(), eo);
    if (!ev.ok()) fail(ev.status().message(), 1);
    StateDict trained;
    check(session_->runtime().save_state(trained));
    auto res = ev.value()->evaluate(trained);
    if (StopSignals::pending() != 0) stop_interrupted_in_evaluation();
    if (!res.ok()) fail(res.status().message());
    check(dir_.write(RunFile::kEvalCsv, train::eval_csv(res.value())));
    if (!args_.quiet)
      std::cout << train::format_eval_table(res.value(), rs_.pipeline->name + " evaluation");
    return train::eval_json(res.value());
  }

  // Wall seconds of this run so far, earlier processes (before a resume) included.
  double wall_seconds() const {
    return wall_before_ +
           std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0_).count();
  }

  const TrainArgs& args_;
  RunStart& rs_;
  const RunDirectory& dir_;
  std::shared_ptr<const Pipeline> final_;
  std::chrono::steady_clock::time_point wall0_;
  std::unique_ptr<TrainSession> session_;
  std::optional<train::RankExchange> exchange_;  // data-parallel training only
  train::JobLog job_log_;                        // there: the job's rows of the episode
  EpisodeReporter* local_log_ = nullptr;         // the session's episode log
  EpisodeReporter* log_ = nullptr;               // the rows written: job_log_ or local_log_
  std::string resumed_from_;                     // the checkpoint a resume loaded ("" none)
  std::optional<UpdateLog> update_log_;          // losses.csv's columns
  std::string current_;  // the plugin running now ("" unless the pipeline lists exactly one)
  size_t next_swap_ = 0;
  int64_t every_ = 1;
  double wall_before_ = 0;  // wall seconds of earlier processes of this run
};

// A rank other than 0 of a data-parallel job: its envs' episodes, in step with rank 0's TrainRun
// (the same exchanges at the same points: resume, every episode's log, the checkpoints, the
// counters); rank 0 writes every file and evaluates.
void train_other_rank(const TrainArgs& args, RunStart& rs) {
  const int rank = dist::world().rank;
  auto failed = [&](const Status& st) {
    if (!st.ok()) fail("rank " + std::to_string(rank) + ": " + st.message());
  };
  train::SessionOptions so;
  so.threads = rs.threads;
  so.collective = rs.collective;
  auto made = TrainSession::create(rs.rank_pipeline, so);
  failed(made.status());
  TrainSession& session = *made.value();
  train::RankExchange exchange(rs.collective, session);
  EpisodeReporter* log = find_reporter(session.runtime());
  if (log == nullptr) fail("pipeline '" + rs.pipeline->name + "' has no episode log resource");
  if (!args.resume.empty()) {
    const std::string chosen = exchange.allgather("").front();  // rank 0's choice
    if (!chosen.empty()) {
      auto job = train::read_checkpoint(chosen);
      failed(job.status());
      auto part = exchange.rank_state(session, job.value());
      failed(part.status());
      failed(session.load_state(part.value()));
    }
  }
  const int64_t every = checkpoint_every(args, rs);
  train::JobLog job_log;
  log->clear();
  while (!session.done()) {
    failed(session.run_episode());
    const bool stop = exchange.merge_logs(*log, StopSignals::pending() != 0, job_log);
    log->clear();
    if (args.halt_after >= 0 && session.next_episode() == args.halt_after) {
      dist::release_peers();
      throw Exit{kHaltExitCode};
    }
    const bool due = session.next_episode() % every == 0 || session.done();
    if (due) failed(exchange.job_state(session, nullptr).status());
    if (stop) {
      if (!due) failed(exchange.job_state(session, nullptr).status());
      dist::release_peers();
      const int sig = StopSignals::pending() != 0 ? StopSignals::pending() : SIGTERM;
      throw Exit{128 + sig};
    }
  }
  exchange.job_counters(session.counters());
}

void run_train(const TrainArgs& args) {
  const auto wall0 = std::chrono::steady_clock::now();
  registry();
  const bool resuming = !args.resume.empty();
  RunStart rs = resuming ? reopen_run(args) : start_run(args);
  const dist::World& world = dist::world();
  if (world.rank != 0) {
    StopSignals signals;
    train_other_rank(args, rs);
    return;
  }
  if (world.size > 1 && !args.quiet) {
    std::cerr << "data-parallel training over " << world.size
              << " MPI ranks, each stepping its block of the envs:\n";
    for (int r = 0; r < world.size; ++r)
      std::cerr << "  rank " << r << ": " << world.places[static_cast<size_t>(r)] << "\n";
  }
  std::shared_ptr<const Pipeline> final_pipeline =
      plan_swaps(rs.pipeline, rs.swaps, PluginLoader::global());
  const std::string hash = train::pipeline_hash(rs.pipeline->canonical);
  if (!resuming) make_run_directory(args, hash, rs);
  StopSignals signals;
  TrainRun run(args, rs, final_pipeline, wall0);
  const ResumePoint from = resuming ? run.resume_from_checkpoint() : ResumePoint{};
  run.train(from);
  run.write_summary(hash);
  if (!args.quiet) std::cerr << "run directory: " << rs.dir->path() << "\n";
}

}  // namespace

void add_train_command(CLI::App& app) {
  auto args = std::make_shared<TrainArgs>();
  CLI::App* cmd = app.add_subcommand("train",
                                     "train a pipeline: run directory with metrics.csv, "
                                     "losses.csv, checkpoints, summary.json; resume and "
                                     "hot swap");
  add_pipeline_args(cmd, args->pipeline);
  if (CLI::Option* f = cmd->get_option("file")) f->required(false);
  cmd->add_option("--out", args->out,
                  "run directory (default runs/<pipeline>-s<seed>-<UTC time>); must be empty "
                  "unless --force");
  cmd->add_flag("--force", args->force,
                "start over in a non-empty --out (removes only the run-directory files)");
  cmd->add_option("--checkpoint-every", args->checkpoint_every,
                  "checkpoint every K schedule episodes (default: episodes/10; always at the end)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--resume", args->resume,
                  "continue the run in RUN_DIR from its last checkpoint (same numbers as an "
                  "uninterrupted run; --threads may differ)");
  cmd->add_option("--swap-at", args->swap_at,
                  "EPISODE=PLUGIN: before schedule episode EPISODE (the `episode` column of "
                  "metrics.csv, 1..episodes-1) hot-swap the pipeline's plugin for PLUGIN, keeping "
                  "state that fits; repeatable");
  cmd->add_flag("--quiet", args->quiet, "no progress line");
  cmd->add_flag("--no-eval", args->no_eval, "skip the final evaluation");
  cmd->add_option("--rank-timeout", args->rank_timeout_s,
                  "data-parallel training (mpirun -np R marlflow train): end the job when a rank "
                  "waits longer than this many seconds for the others (one died or hung)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--halt-after-episode", args->halt_after,
                  "for tests: exit with code 75 once K schedule episodes are done (their rows in "
                  "metrics.csv, no checkpoint, no final files): a simulated kill")
      ->group("");  // hidden
  cmd->callback([args] { run_train(*args); });
}

std::string version_text() {
  return std::string("marlflow ") + MF_GIT_REVISION + (MF_GIT_DIRTY != 0 ? " (dirty)" : "") + "\n" +
         MF_CXX_COMPILER_ID + " " + __VERSION__ + ", " + MF_BUILD_TYPE + ": " + MF_CXX_FLAGS +
         "\nSIMD kernels: " + nn::simd::describe();
}

}  // namespace mf::cli
