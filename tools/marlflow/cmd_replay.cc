// marlflow replay RUN_DIR [--tag TAG] [--episodes K] [--out FILE]: the replay player of a run as
// one self-contained HTML file (tools/report/html_report.h). Reads RUN_DIR/eval[-TAG]-record.json;
// without one (and without --tag) records it first by running this binary as
// `marlflow eval RUN_DIR --record K` (fork/execv, no shell). Writes RUN_DIR/replay.html (or
// --out) atomically and prints its path.
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>

#include "tools/marlflow/commands.h"
#include "tools/report/html_report.h"
#include "tools/report/run_results.h"
#include "tools/train/checkpoint.h"
#include "tools/train/run_dir.h"

namespace mf::cli {
namespace {

using train::RunFile;

[[noreturn]] void fail(const std::string& message) {
  std::cerr << "error: " << message << "\n";
  throw Exit{1};
}

// `path` parsed, or null when it cannot be read or parsed.
nlohmann::ordered_json read_json_or_null(const std::string& path) {
  std::ifstream f(path);
  if (!f) return nullptr;
  try {
    return nlohmann::ordered_json::parse(f);
  } catch (const std::exception&) {
    return nullptr;
  }
}

// Runs `marlflow eval DIR --record K` as a child (this executable); its stdout goes to our
// stderr so that our stdout stays the path of the page.
void record_replay(const std::string& dir, int episodes) {
  const std::string self = "/proc/self/exe", k = std::to_string(episodes);
  std::vector<std::string> args = {"marlflow", "eval", dir, "--record", k};
  std::cerr << "no replay recorded in " << dir << ": running marlflow eval " << dir << " --record "
            << k << "\n";
  std::cout.flush();
  std::cerr.flush();
  const pid_t pid = ::fork();
  if (pid < 0) fail("fork: cannot start marlflow eval");
  if (pid == 0) {
    ::dup2(2, 1);
    std::vector<char*> argv;
    for (std::string& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    ::execv(self.c_str(), argv.data());
    ::_exit(127);
  }
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) fail("waitpid: lost the marlflow eval child");
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
    fail("marlflow eval " + dir + " --record " + k + " failed (" +
         (WIFEXITED(status) ? "exit code " + std::to_string(WEXITSTATUS(status))
                            : "signal " + std::to_string(WTERMSIG(status))) +
         ")");
}

}  // namespace

void add_replay_command(CLI::App& app) {
  auto dir = std::make_shared<std::string>();
  auto tag = std::make_shared<std::string>();
  auto episodes = std::make_shared<int>(3);
  auto out = std::make_shared<std::string>();
  CLI::App* cmd = app.add_subcommand(
      "replay", "the replay player of a run directory as one self-contained HTML file");
  cmd->add_option("run_dir", *dir, "run directory written by marlflow train")->required();
  cmd->add_option("--tag", *tag, "show eval-TAG-record.json (written by marlflow eval --tag TAG)");
  cmd->add_option("--episodes", *episodes,
                  "episodes to record when the run has no record yet (marlflow eval --record K), "
                  "and at most this many shown when given")
      ->check(CLI::Range(1, 100000));
  cmd->add_option("--out", *out, "write the page here instead of RUN_DIR/replay.html");
  cmd->callback([cmd, dir, tag, episodes, out] {
    auto opened = train::RunDirectory::open(*dir);
    if (!opened.ok()) fail(opened.status().message());
    const train::RunDirectory& run = opened.value();
    if (!tag->empty())
      if (std::string e = train::RunDirectory::check_tag(*tag); !e.empty())
        fail("--tag '" + *tag + "': " + e);
    const std::string record_file =
        run.path() + "/eval" + (tag->empty() ? std::string() : "-" + *tag) + "-record.json";
    auto record = report::read_replay(run.path(), *tag);
    if (!record.ok()) fail(record.status().message());
    if (record.value().is_null()) {
      if (!tag->empty())
        fail(record_file + ": missing (record it with marlflow eval " + *dir + " --tag " + *tag +
             " --set ... --record K)");
      record_replay(run.path(), *episodes);
      record = report::read_replay(run.path(), *tag);
      if (!record.ok()) fail(record.status().message());
      if (record.value().is_null()) fail(record_file + ": marlflow eval did not write it");
    }
    nlohmann::ordered_json& rec = record.value();
    if (!rec.is_object() || !rec.contains("episodes") || !rec["episodes"].is_array())
      fail(record_file + ": not a replay record (expected an object with \"episodes\")");
    if (cmd->count("--episodes") > 0 && rec["episodes"].size() > static_cast<size_t>(*episodes))
      rec["episodes"].erase(rec["episodes"].begin() + *episodes, rec["episodes"].end());

    // Label and seed: summary.json (a finished run), else the record and pipeline.json.
    report::Replay replay;
    const nlohmann::ordered_json summary = read_json_or_null(run.file(RunFile::kSummary));
    const nlohmann::ordered_json pipeline = read_json_or_null(run.trained_pipeline_file());
    auto text = [](const nlohmann::ordered_json& j, const char* key) -> std::string {
      return j.is_object() && j.contains(key) && j[key].is_string() ? j[key].get<std::string>()
                                                                    : std::string();
    };
    auto seed = [](const nlohmann::ordered_json& j) -> std::optional<uint64_t> {
      if (j.is_object() && j.contains("seed") && j["seed"].is_number_unsigned())
        return j["seed"].get<uint64_t>();
      return std::nullopt;
    };
    replay.label = text(summary, "pipeline");
    if (replay.label.empty()) replay.label = text(rec, "pipeline");
    if (replay.label.empty()) replay.label = text(pipeline, "pipeline");
    if (!tag->empty()) replay.label += "@" + *tag;
    replay.seed = seed(summary).value_or(seed(pipeline).value_or(0));
    replay.record = std::move(rec);

    const std::string title =
        "marlflow replay: " + replay.label + ", seed " + std::to_string(replay.seed);
    const std::string page = report::render_replay_html(title, {replay});
    const std::string target = out->empty() ? run.path() + "/replay.html" : *out;
    Status written = train::write_file_atomic(target, page);
    if (!written.ok()) fail(target + ": " + written.message());
    std::cout << target << "\n";
  });
}

}  // namespace mf::cli
