#include "tools/report/run_results.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include "tools/train/run_dir.h"

namespace mf::report {
namespace {

using train::RunFile;

std::vector<std::string> split_csv_line(const std::string& line) {
  std::vector<std::string> cells;
  std::stringstream ss(line);
  std::string cell;
  while (std::getline(ss, cell, ',')) cells.push_back(cell);
  if (!line.empty() && line.back() == ',') cells.emplace_back();
  return cells;
}

// A finite double filling the whole cell, or an error naming file:row and the cell.
Status parse_cell(const std::string& file, int row, const std::string& cell, double* out) {
  size_t used = 0;
  try {
    *out = std::stod(cell, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != cell.size())
    return Status::error(file + ":" + std::to_string(row) + ": '" + cell + "' is not a number");
  if (!std::isfinite(*out))
    return Status::error(file + ":" + std::to_string(row) + ": '" + cell + "' is not finite");
  return Status::success();
}

Result<nlohmann::ordered_json> read_json_file(const std::string& path, bool required) {
  std::ifstream f(path);
  if (!f) {
    if (!required) return nlohmann::ordered_json();
    return Status::error(path + ": cannot read");
  }
  try {
    return nlohmann::ordered_json::parse(f);
  } catch (const std::exception& e) {
    return Status::error(path + ": not valid JSON: " + e.what());
  }
}

// The header of `file` and the data rows, each checked to have the header's cell count.
struct Csv {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
};
Result<Csv> read_csv(const std::string& file) {
  std::ifstream f(file);
  if (!f) return Status::error(file + ": cannot read");
  Csv csv;
  std::string line;
  if (!std::getline(f, line)) return Status::error(file + ": empty (no header)");
  csv.header = split_csv_line(line);
  const std::streampos end = [&] {
    std::ifstream g(file, std::ios::binary | std::ios::ate);
    return g.tellg();
  }();
  for (int row = 2; std::getline(f, line); ++row) {
    if (line.empty()) continue;
    std::vector<std::string> cells = split_csv_line(line);
    if (cells.size() != csv.header.size())
      return Status::error(file + ":" + std::to_string(row) + ": " + std::to_string(cells.size()) +
                           " cells, expected " + std::to_string(csv.header.size()));
    csv.rows.push_back(std::move(cells));
  }
  // Every row the writers emit ends with a newline: a last row without one was cut.
  std::ifstream g(file, std::ios::binary);
  if (end > 0) {
    g.seekg(static_cast<std::streamoff>(end) - 1);
    if (g.get() != '\n') return Status::error(file + ": the last row is cut (no newline)");
  }
  return csv;
}

}  // namespace

Result<RunRecord> read_run(const std::string& dir, const std::string& tag) {
  auto opened = train::RunDirectory::open(dir);
  if (!opened.ok()) return opened.status();
  const train::RunDirectory& run_dir = opened.value();
  RunRecord run;
  run.dir = dir;
  const std::string summary_file = run_dir.file(RunFile::kSummary);
  auto summary = read_json_file(summary_file, true);
  if (!summary.ok())
    return Status::error(summary.status().message() + " (is " + dir + " a finished run?)");
  run.summary = std::move(summary.value());
  try {
    run.label = run.summary.at("pipeline").get<std::string>();
    run.seed = run.summary.at("seed").get<uint64_t>();
  } catch (const std::exception& e) {
    return Status::error(summary_file +
                         ": expected \"pipeline\" (string) and \"seed\": " + e.what());
  }
  auto run_json = read_json_file(run_dir.file(RunFile::kRun), false);
  if (!run_json.ok()) return run_json.status();
  run.run = std::move(run_json.value());
  auto manifest = read_json_file(run_dir.file(RunFile::kManifest), false);
  if (!manifest.ok()) return manifest.status();
  run.manifest = std::move(manifest.value());
  auto pipeline = read_json_file(run_dir.trained_pipeline_file(), true);
  if (!pipeline.ok()) return pipeline.status();
  run.pipeline = std::move(pipeline.value());

  const std::string csv_file = run_dir.eval_file(RunFile::kEvalCsv, tag);
  auto csv = read_csv(csv_file);
  if (!csv.ok())
    return Status::error(csv.status().message() + " (run marlflow eval " + dir +
                         (tag.empty() ? std::string() : " --tag " + tag + " --set ...") +
                         " first)");
  std::vector<int> column(metrics::kMetricCount, -1);
  for (metrics::Metric m : metrics::all_metrics()) {
    for (size_t c = 0; c < csv.value().header.size(); ++c)
      if (csv.value().header[c] == metrics::metric_name(m))
        column[static_cast<int>(m)] = static_cast<int>(c);
    if (column[static_cast<int>(m)] < 0)
      return Status::error(csv_file + ": header lacks column '" +
                           std::string(metrics::metric_name(m)) + "'");
  }
  int row = 1;
  for (const auto& cells : csv.value().rows) {
    ++row;
    metrics::EpisodeMetrics e;
    for (metrics::Metric m : metrics::all_metrics()) {
      Status st = parse_cell(csv_file, row, cells[static_cast<size_t>(column[static_cast<int>(m)])],
                             &(e.*metrics::metric_member(m)));
      if (!st.ok()) return st;
    }
    run.eval.push_back(e);
  }
  if (run.eval.empty()) return Status::error(csv_file + ": no evaluation episodes");
  return run;
}

const std::vector<double>* TrainingLog::column(std::string_view name) const {
  for (size_t c = 0; c < names.size(); ++c)
    if (names[c] == name) return &columns[c];
  return nullptr;
}

Result<TrainingLog> read_training_log(const std::string& dir) {
  auto opened = train::RunDirectory::open(dir);
  if (!opened.ok()) return opened.status();
  const std::string file = opened.value().file(RunFile::kMetrics);
  auto csv = read_csv(file);
  if (!csv.ok()) return csv.status();
  TrainingLog log;
  log.names = csv.value().header;
  log.columns.assign(log.names.size(), {});
  for (auto& c : log.columns) c.reserve(csv.value().rows.size());
  int row = 1;
  for (const auto& cells : csv.value().rows) {
    ++row;
    for (size_t c = 0; c < cells.size(); ++c) {
      double v = 0.0;
      Status st = parse_cell(file, row, cells[c], &v);
      if (!st.ok()) return st;
      log.columns[c].push_back(v);
    }
  }
  return log;
}

Result<nlohmann::ordered_json> read_replay(const std::string& dir, const std::string& tag) {
  return read_json_file(dir + "/eval" + (tag.empty() ? std::string() : "-" + tag) + "-record.json",
                        false);
}

}  // namespace mf::report
