// marlflow train PIPELINE [--seed S] [--threads T] [--set k=v] [--out DIR] [--checkpoint-every K]
//                [--swap-at EPISODE=PLUGIN]... [--quiet] [--no-eval] [--force]
// marlflow train --resume RUN_DIR [--threads T]
// Runs the schedule one schedule episode at a time through mf::train::TrainSession, writes the run
// directory (docs/cli.md: pipeline.json, run.json, manifest.json, metrics.csv, checkpoints/,
// summary.json, eval.csv, pipeline_final.json after a swap) and evaluates at the end.
#include <sys/resource.h>
#include <unistd.h>
#include <xxhash.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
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

#include "graph/plugin_loader.h"
#include "graph/report.h"
#include "tools/marlflow/commands.h"
#include "tools/train/checkpoint.h"
#include "tools/train/evaluator.h"
#include "tools/train/run_dir.h"
#include "tools/train/train_session.h"

#ifndef MF_GIT_REVISION
#define MF_GIT_REVISION "unknown"
#endif
#ifndef MF_GIT_DIRTY
#define MF_GIT_DIRTY 0
#endif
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
using train::TrainSession;

constexpr int kRunFormatVersion = 1;
constexpr int kHaltExitCode = 75;  // --halt-after-episode (tests): a simulated kill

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

std::string hex64(uint64_t v) {
  char b[17];
  std::snprintf(b, sizeof b, "%016llx", static_cast<unsigned long long>(v));
  return b;
}

std::string pipeline_hash(const nlohmann::json& canonical) {
  const std::string text = canonical.dump();
  return hex64(XXH64(text.data(), text.size(), 0));
}

std::string read_text(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

void write_json(const std::string& path, const ojson& j) {
  check(train::write_file_atomic(path, j.dump(2) + "\n"));
}

std::string utc_stamp() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char b[32];
  std::strftime(b, sizeof b, "%Y%m%dT%H%M%SZ", &tm);
  return b;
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
  m["hardware_threads"] = static_cast<int64_t>(::sysconf(_SC_NPROCESSORS_ONLN));
  m["threads"] = threads;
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
  Progress(bool quiet, const TrainSession& s)
      : quiet_(quiet),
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
    const train::Counters c = s.counters();
    const double secs = s.train_seconds();
    const double sps = secs > 0 ? static_cast<double>(c.env_steps) / secs : 0.0;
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
                  static_cast<long long>(c.env_steps), sps, eta, ret, cov);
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
  bool quiet_, tty_;
  bool printed_ = false;
  int64_t start_episode_;
  double start_secs_;
  std::chrono::steady_clock::time_point last_print_{};
};

// Known run-directory entries (what --force removes; nothing else is touched).
const char* const kRunEntries[] = {"pipeline.json", "pipeline_final.json", "run.json",
                                   "manifest.json", "metrics.csv",         "summary.json",
                                   "eval.csv",      "checkpoints"};

bool dir_is_empty(const fs::path& d) {
  return !fs::exists(d) || (fs::is_directory(d) && fs::is_empty(d));
}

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
  LoadOptions opt;
  opt.load_plugin = plugin_loader();
  LoadResult r = load_pipeline_json(j, registry(), opt, label, ".");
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

void run_train(const TrainArgs& args) {
  const auto wall0 = std::chrono::steady_clock::now();
  registry();
  PluginLoader& loader = PluginLoader::global();
  const bool resuming = !args.resume.empty();

  std::string run_dir;
  ojson run;
  std::vector<Swap> swaps;
  std::optional<int> threads = args.pipeline->threads;
  std::shared_ptr<const Pipeline> pipeline;

  if (resuming) {
    run_dir = args.resume;
    if (!args.pipeline->file.empty())
      fail("--resume takes the pipeline from " + run_dir + "/pipeline.json; drop PIPELINE");
    if (!args.swap_at.empty() || !args.pipeline->sets.empty() || args.pipeline->seed)
      fail("--resume re-applies the recorded seed, --set and --swap-at of " + run_dir +
           "/run.json; do not pass them again");
    const std::string run_path = (fs::path(run_dir) / "run.json").string();
    if (!fs::exists(run_path))
      fail("'" + run_dir + "' is not a marlflow train run directory (no run.json)");
    try {
      run = ojson::parse(read_text(run_path));
    } catch (const std::exception& e) {
      fail("'" + run_path + "' is not valid JSON: " + e.what());
    }
    if (run.value("version", 0) != kRunFormatVersion)
      fail("'" + run_path + "' has run format version " + std::to_string(run.value("version", 0)) +
           ", this marlflow writes version " + std::to_string(kRunFormatVersion));
    std::vector<std::string> sets = run.value("sets", std::vector<std::string>{});
    LoadResult r = load_with((fs::path(run_dir) / "pipeline.json").string(),
                             run.at("seed").get<uint64_t>(), sets);
    if (!r.ok()) fail("cannot reload " + run_dir + "/pipeline.json");
    pipeline = r.pipeline;
    if (pipeline_hash(pipeline->canonical) != run.value("pipeline_hash", ""))
      fail(run_dir + "/pipeline.json does not match the hash recorded in run.json (edited?)");
    if (!threads && run.contains("threads") && run["threads"].is_number_integer())
      threads = run["threads"].get<int>();
    for (const auto& s : run.value("swap_at", ojson::array()))
      swaps.push_back(Swap{s.at("episode").get<int64_t>(), s.at("plugin").get<std::string>()});
  } else {
    if (args.pipeline->file.empty()) fail("PIPELINE is required (or --resume RUN_DIR)");
    auto parsed = parse_swaps(args.swap_at);
    if (!parsed.ok()) fail(parsed.status().message());
    swaps = parsed.value();
    LoadResult r = load_with(args.pipeline->file, args.pipeline->seed, args.pipeline->sets);
    if (!r.ok()) throw Exit{1};
    pipeline = r.pipeline;
  }
  const int64_t total = pipeline->schedule.episodes;
  // Swaps: episode range and plugins, checked before anything is written.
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
  // What runs after the swaps (pipeline_final.json), validated before training starts.
  nlohmann::json final_json = pipeline->canonical;
  std::shared_ptr<const Pipeline> final_pipeline = pipeline;
  if (!swaps.empty()) {
    std::string from = pipeline->plugins.front();
    for (const Swap& s : swaps) {
      final_json = train::rename_plugin(final_json, from, s.plugin, &registry());
      from = s.plugin;
    }
    auto fp = load_json_pipeline(final_json, "pipeline_final.json");
    if (!fp.ok()) fail("the pipeline after --swap-at does not validate: " + fp.status().message());
    final_pipeline = fp.value();
  }
  const std::string hash = pipeline_hash(pipeline->canonical);

  if (!resuming) {
    run_dir = args.out;
    if (run_dir.empty())
      run_dir = (fs::path("runs") /
                 (pipeline->name + "-s" + std::to_string(pipeline->seed) + "-" + utc_stamp()))
                    .string();
    if (!dir_is_empty(run_dir)) {
      if (!fs::is_directory(run_dir)) fail("--out '" + run_dir + "' exists and is not a directory");
      if (!args.force) {
        const std::string rp = (fs::path(run_dir) / "run.json").string();
        std::string why = "it is not a marlflow train run";
        if (fs::exists(rp)) {
          try {
            ojson other = ojson::parse(read_text(rp));
            why =
                other.value("pipeline_hash", "") == hash
                    ? "it holds a run of this pipeline: continue it with --resume " + run_dir
                    : "it holds a run of another pipeline ('" + other.value("pipeline", "") + "')";
          } catch (const std::exception&) {
          }
        }
        fail("--out '" + run_dir + "' is not empty (" + why + "); use --force to start over");
      }
      for (const char* e : kRunEntries) fs::remove_all(fs::path(run_dir) / e);
    }
    std::error_code ec;
    fs::create_directories(fs::path(run_dir) / "checkpoints", ec);
    if (ec) fail("cannot create '" + run_dir + "': " + ec.message());
    run = ojson::object();
    run["version"] = kRunFormatVersion;
    run["file"] = args.pipeline->file;
    run["pipeline"] = pipeline->name;
    run["pipeline_hash"] = hash;
    run["seed"] = pipeline->seed;
    run["threads"] = threads ? ojson(*threads) : ojson(nullptr);
    run["sets"] = args.pipeline->sets;
    run["swap_at"] = swaps_json(swaps);
    run["checkpoint_every"] = args.checkpoint_every;
    write_json((fs::path(run_dir) / "pipeline.json").string(), ojson(pipeline->canonical));
    write_json((fs::path(run_dir) / "run.json").string(), run);
  }
  const fs::path dir(run_dir);
  int64_t every = run.value("checkpoint_every", int64_t{0});
  if (resuming && args.checkpoint_every > 0) every = args.checkpoint_every;
  if (every <= 0) every = std::max<int64_t>(1, total / 10);

  train::SessionOptions so;
  so.threads = threads;
  auto made = TrainSession::create(pipeline, so);
  if (!made.ok()) fail(made.status().message());
  TrainSession& session = *made.value();
  write_json((dir / "manifest.json").string(), manifest_json(session.runtime().threads()));

  EpisodeReporter* log = find_reporter(session.runtime());
  if (log == nullptr) fail("pipeline '" + pipeline->name + "' has no episode log resource");
  std::string current = pipeline->plugins.size() == 1 ? pipeline->plugins.front() : "";
  size_t next_swap = 0;
  auto apply_swap = [&](const Swap& s, bool print) {
    auto lines = train::swap_plugin(session, loader, current, s.plugin);
    if (!lines.ok()) fail(lines.status().message());
    if (print) {
      std::cerr << "swap at episode " << s.episode << ": " << current << " -> " << s.plugin << "\n";
      for (const auto& l : lines.value()) std::cerr << "  " << l.text() << "\n";
    }
    current = s.plugin;
    log = find_reporter(session.runtime());  // the log is not a plugin's, but look again
    if (log == nullptr) fail("the episode log is gone after the swap to " + s.plugin);
    // Written at the first swap, so `marlflow eval` on a later checkpoint of an unfinished run
    // finds what ran.
    write_json((dir / "pipeline_final.json").string(), ojson(final_pipeline->canonical));
  };

  const std::string csv_path = (dir / "metrics.csv").string();
  int64_t csv_bytes = 0;
  double wall_before = 0;  // wall seconds of earlier processes of this run
  if (resuming) {
    auto latest = train::latest_checkpoint(run_dir);
    if (latest.ok()) {
      auto state = train::read_checkpoint(latest.value());
      if (!state.ok()) fail(state.status().message());
      const auto ne = state.value().ints.find("session.next_episode");
      const int64_t at = ne == state.value().ints.end() ? 0 : ne->second;
      // Swaps that happened before the checkpoint: create, swap, then load the state.
      while (next_swap < swaps.size() && swaps[next_swap].episode < at)
        apply_swap(swaps[next_swap++], false);
      StateDict extra;
      check(session.load_state(state.value(), &extra), "checkpoint '" + latest.value() + "'");
      csv_bytes = extra.ints.count("metrics_csv_bytes") ? extra.ints.at("metrics_csv_bytes") : 0;
      wall_before = extra.scalars.count("wall_seconds") ? extra.scalars.at("wall_seconds") : 0.0;
      if (!fs::exists(csv_path) || static_cast<int64_t>(fs::file_size(csv_path)) < csv_bytes)
        fail(csv_path + " is shorter than checkpoint '" + latest.value() + "' records (" +
             std::to_string(csv_bytes) + " bytes)");
      fs::resize_file(csv_path, static_cast<uintmax_t>(csv_bytes));
      if (!args.quiet)
        std::cerr << "resuming " << run_dir << " from " << latest.value() << " (episode " << at
                  << "/" << total << ")\n";
    } else if (!args.quiet) {
      std::cerr << "resuming " << run_dir << ": no checkpoint yet, starting from episode 0\n";
    }
  }
  FILE* csv = std::fopen(csv_path.c_str(), csv_bytes > 0 ? "ab" : "wb");
  if (csv == nullptr) fail("cannot write '" + csv_path + "'");
  auto write_csv = [&](const std::string& text) {
    if (text.empty()) return;
    if (std::fwrite(text.data(), 1, text.size(), csv) != text.size() || std::fflush(csv) != 0)
      fail("failed writing '" + csv_path + "'");
    csv_bytes += static_cast<int64_t>(text.size());
  };
  if (csv_bytes == 0) write_csv(csv_header(*log));
  log->clear();

  auto keep_checkpoints = [&]() {
    std::vector<fs::path> ckpts;
    for (const auto& e : fs::directory_iterator(dir / "checkpoints")) {
      const std::string n = e.path().filename().string();
      if (n.rfind("episode-", 0) == 0 && e.path().extension() == ".ckpt") ckpts.push_back(e.path());
    }
    std::sort(ckpts.begin(), ckpts.end());
    for (size_t i = 0; i + 2 < ckpts.size(); ++i) fs::remove(ckpts[i]);
  };
  auto checkpoint = [&]() {
    StateDict extra;
    extra.ints["metrics_csv_bytes"] = csv_bytes;
    extra.scalars["wall_seconds"] =
        wall_before +
        std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
    const std::string path = train::checkpoint_path(run_dir, session.next_episode());
    check(session.save_checkpoint(path, &extra));
    check(train::write_file_atomic((dir / "checkpoints" / "LATEST").string(),
                                   fs::path(path).filename().string() + "\n"));
    keep_checkpoints();
  };

  Progress progress(args.quiet, session);
  std::string text;
  while (!session.done()) {
    if (next_swap < swaps.size() && swaps[next_swap].episode == session.next_episode()) {
      progress.interrupt();
      apply_swap(swaps[next_swap++], true);
    }
    check(session.run_episode());
    const int64_t rows = log->num_rows();
    text.clear();
    for (int64_t i = 0; i < rows; ++i) {
      const double* row = log->row(i);
      for (size_t c = 0; c < log->columns().size(); ++c) {
        if (c) text += ',';
        append_number(text, row[c]);
      }
      text += '\n';
    }
    write_csv(text);
    progress.update(session, log, session.done());
    log->clear();
    if (args.halt_after >= 0 && session.next_episode() == args.halt_after) {
      std::fclose(csv);
      progress.interrupt();
      std::cerr << "halted after episode " << args.halt_after << " (--halt-after-episode)\n";
      throw Exit{kHaltExitCode};
    }
    if (session.next_episode() % every == 0 || session.done()) checkpoint();
  }
  std::fclose(csv);

  const train::Counters c = session.counters();
  ojson summary;
  summary["pipeline"] = pipeline->name;
  summary["pipeline_hash"] = hash;
  if (!swaps.empty()) summary["final_plugin"] = current;
  summary["seed"] = pipeline->seed;
  summary["threads"] = session.runtime().threads();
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
  ojson tail = tail_means(csv_path, &tail_rows);
  summary["train_tail"] = {{"rows", tail_rows}, {"means", tail}};

  if (args.no_eval) {
    summary["eval"] = nullptr;
  } else if (!final_pipeline->evaluation.present) {
    if (!args.quiet) std::cerr << "no \"evaluation\" section: skipping the final evaluation\n";
    summary["eval"] = nullptr;
  } else {
    train::EvalOptions eo;
    eo.threads = session.runtime().threads();
    eo.load_plugin = plugin_loader();
    auto ev = train::Evaluator::create(*final_pipeline, registry(), eo);
    if (!ev.ok()) fail(ev.status().message(), 1);
    StateDict trained;
    check(session.runtime().save_state(trained));
    auto res = ev.value()->evaluate(trained);
    if (!res.ok()) fail(res.status().message());
    check(train::write_text_atomic((dir / "eval.csv").string(), train::eval_csv(res.value())));
    summary["eval"] = train::eval_json(res.value());
    if (!args.quiet)
      std::cout << train::format_eval_table(res.value(), pipeline->name + " evaluation");
  }
  summary["peak_rss_mb"] = peak_rss_mb();
  summary["wall_s"] =
      wall_before + std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  write_json((dir / "summary.json").string(), summary);
  if (!args.quiet) std::cerr << "run directory: " << run_dir << "\n";
}

}  // namespace

void add_train_command(CLI::App& app) {
  auto args = std::make_shared<TrainArgs>();
  CLI::App* cmd = app.add_subcommand(
      "train",
      "train a pipeline: run directory with metrics.csv, checkpoints, summary.json; resume and "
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
  cmd->add_option("--halt-after-episode", args->halt_after,
                  "for tests: exit with code 75 once K schedule episodes are done (their rows in "
                  "metrics.csv, no checkpoint, no final files): a simulated kill")
      ->group("");  // hidden
  cmd->callback([args] { run_train(*args); });
}

}  // namespace mf::cli
