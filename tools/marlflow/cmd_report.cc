// marlflow report RUN_DIR... [--out FILE]: the results table of spec/metrics.md ("Evaluation
// protocol") over finished run directories. Runs are grouped by pipeline name (one group per
// algorithm / setting); each run of a group is one seed. Per group and metric: mean ± sample std
// over all evaluation episodes of all seeds, the episode and seed counts and the Student-t 95%
// confidence interval of the per-seed means (operators/metrics/results_table.h).
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "operators/metrics/results_table.h"
#include "tools/marlflow/commands.h"
#include "tools/train/checkpoint.h"
#include "tools/train/run_dir.h"

namespace mf::cli {
namespace {

using train::RunFile;

struct RunEval {
  std::string pipeline;
  uint64_t seed = 0;
  std::vector<metrics::EpisodeMetrics> episodes;
};

[[noreturn]] void fail(const std::string& message) {
  std::cerr << "error: " << message << "\n";
  throw Exit{1};
}

std::vector<std::string> split_csv_line(const std::string& line) {
  std::vector<std::string> cells;
  std::stringstream ss(line);
  std::string cell;
  while (std::getline(ss, cell, ',')) cells.push_back(cell);
  return cells;
}

// summary.json (pipeline name, seed) and eval.csv (one row per evaluation episode) of a run.
RunEval read_run(const std::string& path, const std::string& tag) {
  RunEval run;
  auto opened = train::RunDirectory::open(path);
  if (!opened.ok()) fail(opened.status().message());
  const train::RunDirectory& dir = opened.value();
  const std::string summary = dir.file(RunFile::kSummary);
  std::ifstream sf(summary);
  if (!sf) fail(summary + ": cannot read (is " + path + " a finished run?)");
  nlohmann::json s;
  try {
    s = nlohmann::json::parse(sf);
    run.pipeline = s.at("pipeline").get<std::string>();
    run.seed = s.at("seed").get<uint64_t>();
  } catch (const std::exception& e) {
    fail(summary + ": expected a JSON object with \"pipeline\" and \"seed\": " + e.what());
  }
  const std::string csv = dir.eval_file(RunFile::kEvalCsv, tag);
  std::ifstream cf(csv);
  if (!cf)
    fail(csv + ": cannot read (run marlflow eval " + path +
         (tag.empty() ? std::string() : " --tag " + tag + " --set ...") + " first)");
  std::string line;
  std::getline(cf, line);
  const std::vector<std::string> header = split_csv_line(line);
  std::vector<int> column(metrics::kMetricCount, -1);
  for (metrics::Metric m : metrics::all_metrics()) {
    for (size_t c = 0; c < header.size(); ++c)
      if (header[c] == metrics::metric_name(m)) column[static_cast<int>(m)] = static_cast<int>(c);
    if (column[static_cast<int>(m)] < 0)
      fail(csv + ": header lacks column '" + std::string(metrics::metric_name(m)) + "'");
  }
  for (int row = 2; std::getline(cf, line); ++row) {
    if (line.empty()) continue;
    const std::vector<std::string> cells = split_csv_line(line);
    if (cells.size() != header.size())
      fail(csv + ":" + std::to_string(row) + ": " + std::to_string(cells.size()) +
           " cells, expected " + std::to_string(header.size()));
    metrics::EpisodeMetrics e;
    for (metrics::Metric m : metrics::all_metrics()) {
      const std::string& cell = cells[static_cast<size_t>(column[static_cast<int>(m)])];
      try {
        e.*metrics::metric_member(m) = std::stod(cell);
      } catch (const std::exception&) {
        fail(csv + ":" + std::to_string(row) + ": '" + cell + "' is not a number");
      }
    }
    run.episodes.push_back(e);
  }
  if (run.episodes.empty()) fail(csv + ": no evaluation episodes");
  return run;
}

}  // namespace

void add_report_command(CLI::App& app) {
  auto dirs = std::make_shared<std::vector<std::string>>();
  auto out = std::make_shared<std::string>();
  auto precision = std::make_shared<int>(3);
  auto tag = std::make_shared<std::string>();
  CLI::App* cmd = app.add_subcommand(
      "report", "results table (metrics.md protocol) over finished run directories");
  cmd->add_option("run_dirs", *dirs,
                  "run directories of marlflow train (grouped by pipeline name; one seed each)")
      ->required();
  cmd->add_option("--out", *out, "also write the tables to this Markdown file (atomically)");
  cmd->add_option("--precision", *precision, "digits after the decimal point")
      ->check(CLI::Range(0, 12));
  cmd->add_option("--tag", *tag,
                  "report the evaluations written by marlflow eval --tag TAG (eval-TAG.csv); "
                  "groups are labelled <pipeline>@<tag>");
  cmd->callback([dirs, out, precision, tag] {
    if (!tag->empty())
      if (std::string e = train::RunDirectory::check_tag(*tag); !e.empty())
        fail("--tag '" + *tag + "': " + e);
    std::vector<metrics::AlgorithmResult> results;  // in order of first appearance
    std::map<std::string, size_t> index;
    std::map<std::string, std::set<uint64_t>> seeds;
    for (const std::string& d : *dirs) {
      RunEval run = read_run(d, *tag);
      if (!tag->empty()) run.pipeline += "@" + *tag;
      if (!seeds[run.pipeline].insert(run.seed).second)
        fail(d + ": a second run of pipeline '" + run.pipeline + "' with seed " +
             std::to_string(run.seed) + " (each run of a group must be another seed)");
      auto [it, added] = index.emplace(run.pipeline, results.size());
      if (added) results.push_back(metrics::AlgorithmResult{run.pipeline, {}});
      results[it->second].seeds.push_back(std::move(run.episodes));
    }
    metrics::TableOptions options;
    options.precision = *precision;
    const std::string text =
        "## Evaluation results\n\n" + metrics::format_results_table(results, options) +
        "\n## All episodes of all seeds\n\n" + metrics::format_metric_matrix(results, options);
    std::cout << text;
    if (!out->empty()) {
      Status st = train::write_file_atomic(*out, text);
      if (!st.ok()) fail(*out + ": " + st.message());
    }
  });
}

}  // namespace mf::cli
