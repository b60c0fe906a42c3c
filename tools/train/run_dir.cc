#include "tools/train/run_dir.h"

#include <signal.h>
#include <unistd.h>
#include <xxhash.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <vector>

#include "tools/train/checkpoint.h"

namespace mf::train {

std::string pipeline_hash(const nlohmann::json& canonical) {
  const std::string text = canonical.dump();
  char b[17];
  std::snprintf(b, sizeof b, "%016llx",
                static_cast<unsigned long long>(XXH64(text.data(), text.size(), 0)));
  return b;
}

namespace {

namespace fs = std::filesystem;
using ojson = nlohmann::ordered_json;

constexpr const char* kCheckpoints = "checkpoints";
constexpr const char* kLatest = "LATEST";
constexpr RunFile kAllFiles[] = {RunFile::kPipeline, RunFile::kFinalPipeline, RunFile::kRun,
                                 RunFile::kManifest, RunFile::kMetrics,       RunFile::kLosses,
                                 RunFile::kSummary,  RunFile::kEvalCsv,       RunFile::kEvalJson};

std::string read_text(const fs::path& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

std::string utc_stamp() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char b[32];
  std::strftime(b, sizeof b, "%Y%m%dT%H%M%SZ", &tm);
  return b;
}

bool is_checkpoint_file(const fs::path& p) {
  return p.filename().string().rfind("episode-", 0) == 0 && p.extension() == ".ckpt";
}

// The writer PID of a write_file_atomic temp file name (".NAME.tmp.PID"), or 0 for another name.
long temp_file_pid(const std::string& name) {
  const size_t at = name.rfind(".tmp.");
  if (name.empty() || name[0] != '.' || at == std::string::npos || at == 0) return 0;
  const std::string digits = name.substr(at + 5);
  if (digits.empty() || digits.size() > 10) return 0;
  long pid = 0;
  for (char c : digits) {
    if (c < '0' || c > '9') return 0;
    pid = pid * 10 + (c - '0');
  }
  return pid;
}

// Our own PID counts as gone: this process is not writing while it cleans up (the file is from an
// earlier process that had the same PID).
bool process_alive(long pid) {
  if (pid <= 0 || pid > 0x7fffffffL || pid == static_cast<long>(::getpid())) return false;
  return ::kill(static_cast<pid_t>(pid), 0) == 0 || errno == EPERM;
}

}  // namespace

const char* RunDirectory::name(RunFile f) {
  switch (f) {
    case RunFile::kPipeline:
      return "pipeline.json";
    case RunFile::kFinalPipeline:
      return "pipeline_final.json";
    case RunFile::kRun:
      return "run.json";
    case RunFile::kManifest:
      return "manifest.json";
    case RunFile::kMetrics:
      return "metrics.csv";
    case RunFile::kLosses:
      return "losses.csv";
    case RunFile::kSummary:
      return "summary.json";
    case RunFile::kEvalCsv:
      return "eval.csv";
    case RunFile::kEvalJson:
      return "eval.json";
  }
  return "";
}

std::string RunDirectory::default_path(const std::string& pipeline, uint64_t seed) {
  return (fs::path("runs") / (pipeline + "-s" + std::to_string(seed) + "-" + utc_stamp())).string();
}

Result<RunDirectory> RunDirectory::open(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) return Status::error("run directory '" + path + "' does not exist");
  if (!fs::is_directory(path, ec))
    return Status::error("'" + path + "' is not a directory (expected a run directory)");
  RunDirectory d(path);
  if (!d.has(RunFile::kPipeline))
    return Status::error("'" + path + "' is not a marlflow train run directory (no " +
                         name(RunFile::kPipeline) + ")");
  return d;
}

Result<RunDirectory> RunDirectory::create(const std::string& path, bool force,
                                          const std::string& pipeline_hash) {
  RunDirectory d(path);
  std::error_code ec;
  if (fs::exists(path, ec) && !(fs::is_directory(path, ec) && fs::is_empty(path, ec))) {
    if (!fs::is_directory(path, ec))
      return Status::error("'" + path + "' exists and is not a directory");
    if (!force) {
      std::string why = "it is not a marlflow train run";
      if (d.has(RunFile::kRun)) {
        try {
          const ojson other = ojson::parse(read_text(d.file(RunFile::kRun)));
          why = other.value("pipeline_hash", "") == pipeline_hash
                    ? "it holds a run of this pipeline: continue it with --resume " + path
                    : "it holds a run of another pipeline ('" + other.value("pipeline", "") + "')";
        } catch (const std::exception&) {
        }
      }
      return Status::error("'" + path + "' is not empty (" + why + "); use --force to start over");
    }
    for (RunFile f : kAllFiles) fs::remove_all(d.file(f), ec);
    fs::remove_all(d.checkpoints_dir(), ec);
    (void)d.remove_orphan_temp_files();
  }
  fs::create_directories(d.checkpoints_dir(), ec);
  if (ec) return Status::error("'" + path + "' cannot be created: " + ec.message());
  return d;
}

std::string RunDirectory::file(RunFile f) const {
  return (fs::path(path_) / name(f)).string();
}

std::string RunDirectory::eval_file(RunFile f, const std::string& tag) const {
  if (tag.empty() || (f != RunFile::kEvalCsv && f != RunFile::kEvalJson)) return file(f);
  return (fs::path(path_) / ("eval-" + tag + (f == RunFile::kEvalCsv ? ".csv" : ".json"))).string();
}

std::string RunDirectory::check_tag(const std::string& tag) {
  if (tag.empty() || tag.size() > 64) return "a tag has 1 to 64 characters";
  if (tag[0] == '.') return "a tag does not start with '.'";
  for (char c : tag)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.'))
      return std::string("a tag holds only letters, digits, '_', '-' and '.', not '") + c + "'";
  return "";
}

bool RunDirectory::has(RunFile f) const {
  std::error_code ec;
  return fs::exists(file(f), ec);
}

std::string RunDirectory::trained_pipeline_file() const {
  return file(has(RunFile::kFinalPipeline) ? RunFile::kFinalPipeline : RunFile::kPipeline);
}

Result<ojson> RunDirectory::read_run() const {
  const std::string p = file(RunFile::kRun);
  if (!has(RunFile::kRun))
    return Status::error("'" + path_ + "' is not a marlflow train run directory (no " +
                         name(RunFile::kRun) + ")");
  ojson run;
  try {
    run = ojson::parse(read_text(p));
  } catch (const std::exception& e) {
    return Status::error("'" + p + "' is not valid JSON: " + e.what());
  }
  const int version = run.is_object() ? run.value("version", 0) : 0;
  if (version != kRunFormatVersion)
    return Status::error("'" + p + "' has run format version " + std::to_string(version) +
                         ", this marlflow writes version " + std::to_string(kRunFormatVersion));
  return run;
}

std::string RunDirectory::checkpoints_dir() const {
  return (fs::path(path_) / kCheckpoints).string();
}

std::string RunDirectory::checkpoint_path(int64_t episodes_done) const {
  char b[32];
  std::snprintf(b, sizeof b, "episode-%06lld.ckpt", static_cast<long long>(episodes_done));
  return (fs::path(checkpoints_dir()) / b).string();
}

Result<std::string> RunDirectory::latest_checkpoint() const {
  const fs::path latest = fs::path(checkpoints_dir()) / kLatest;
  std::ifstream f(latest);
  if (!f) return Status::error("'" + path_ + "' has no checkpoint (no " + latest.string() + ")");
  std::string name;
  std::getline(f, name);
  while (!name.empty() && (name.back() == '\n' || name.back() == '\r' || name.back() == ' '))
    name.pop_back();
  if (name.empty() || name.find('/') != std::string::npos)
    return Status::error("'" + latest.string() + "' does not name a checkpoint file");
  const fs::path p = fs::path(checkpoints_dir()) / name;
  if (!fs::exists(p))
    return Status::error("'" + latest.string() + "' names " + p.string() + ", which is missing");
  return p.string();
}

std::vector<std::string> RunDirectory::checkpoint_files() const {
  std::vector<std::string> out;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(checkpoints_dir(), ec))
    if (is_checkpoint_file(e.path()) && checkpoint_episode(e.path().string()) >= 0)
      out.push_back(e.path().string());
  std::sort(out.begin(), out.end(), [](const std::string& a, const std::string& b) {
    return checkpoint_episode(a) > checkpoint_episode(b);
  });
  return out;
}

int64_t RunDirectory::checkpoint_episode(const std::string& path) {
  const std::string name = fs::path(path).filename().string();
  const std::string pre = "episode-", suf = ".ckpt";
  if (name.size() <= pre.size() + suf.size() || name.rfind(pre, 0) != 0 ||
      name.compare(name.size() - suf.size(), suf.size(), suf) != 0)
    return -1;
  const std::string digits = name.substr(pre.size(), name.size() - pre.size() - suf.size());
  if (digits.size() > 18) return -1;
  int64_t v = 0;
  for (char c : digits) {
    if (c < '0' || c > '9') return -1;
    v = v * 10 + (c - '0');
  }
  return v;
}

Status RunDirectory::ensure_checkpoints_dir() const {
  std::error_code ec;
  fs::create_directories(checkpoints_dir(), ec);
  if (ec) return Status::error("cannot create '" + checkpoints_dir() + "': " + ec.message());
  return Status();
}

std::vector<std::string> RunDirectory::remove_orphan_temp_files() const {
  std::vector<std::string> removed;
  for (const std::string& d : {path_, checkpoints_dir()}) {
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(d, ec)) {
      const long pid = temp_file_pid(e.path().filename().string());
      if (pid == 0 || process_alive(pid) || !e.is_regular_file(ec)) continue;
      if (fs::remove(e.path(), ec)) removed.push_back(e.path().string());
    }
  }
  return removed;
}

Result<StateDict> RunDirectory::read_latest_checkpoint(std::string* path) const {
  auto latest = latest_checkpoint();
  if (!latest.ok()) return latest.status();
  if (path != nullptr) *path = latest.value();
  return read_checkpoint(latest.value());
}

Status RunDirectory::commit_checkpoint(const std::string& path) const {
  const fs::path dir = checkpoints_dir();
  MF_RETURN_IF_ERROR(
      write_file_atomic((dir / kLatest).string(), fs::path(path).filename().string() + "\n"));
  std::vector<fs::path> ckpts;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (is_checkpoint_file(e.path()) && checkpoint_episode(e.path().string()) >= 0)
      ckpts.push_back(e.path());
  if (ec) return Status::error("cannot list '" + dir.string() + "': " + ec.message());
  // Files past the committed one are stale (a resume fell back behind them): removed, so that
  // the kept ones are the committed checkpoint and the newest before it.
  const int64_t at = checkpoint_episode(path);
  std::vector<fs::path> kept;
  for (const fs::path& p : ckpts) {
    if (checkpoint_episode(p.string()) > at)
      fs::remove(p, ec);
    else
      kept.push_back(p);
  }
  std::sort(kept.begin(), kept.end());
  for (size_t i = 0; i + kKeepCheckpoints < kept.size(); ++i) fs::remove(kept[i], ec);
  return Status();
}

Status RunDirectory::write(RunFile f, const std::string& bytes) const {
  return write_file_atomic(file(f), bytes);
}

std::string json_file_text(const ojson& j) {
  return j.dump(2, ' ', false, ojson::error_handler_t::replace) + "\n";
}

Status RunDirectory::write_json(RunFile f, const ojson& j) const {
  return write(f, json_file_text(j));
}

}  // namespace mf::train
