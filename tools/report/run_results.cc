#include "tools/report/run_results.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>

#include "operators/metrics/statistics.h"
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

// The evaluation eval[-TAG].csv was written with: eval[-TAG].json (`marlflow eval` writes it
// right after the csv), else for the untagged file summary.json's "eval" (`marlflow train`).
// `source` receives the file it came from.
Result<nlohmann::ordered_json> expected_evaluation(const train::RunDirectory& run_dir,
                                                   const std::string& tag,
                                                   const nlohmann::ordered_json& summary,
                                                   std::string* source) {
  *source = run_dir.eval_file(RunFile::kEvalJson, tag);
  auto j = read_json_file(*source, false);
  if (!j.ok()) return j.status();
  if (!j.value().is_null()) return j;
  if (tag.empty() && summary.is_object() && summary.contains("eval") &&
      !summary["eval"].is_null()) {
    *source = run_dir.file(RunFile::kSummary) + " (\"eval\")";
    return summary["eval"];
  }
  return Status::error(run_dir.eval_file(RunFile::kEvalCsv, tag) + ": no " +
                       run_dir.eval_file(RunFile::kEvalJson, tag) +
                       (tag.empty() ? std::string(" and no \"eval\" in summary.json") : "") +
                       " to check it against");
}

// eval[-TAG].csv (its episodes parsed as `episodes`) against the evaluation it was written with:
// the same episode count and, per metric, the same mean (summarize of the parsed cells, which
// %.17g round-trips: equal up to rounding).
Status check_evaluation(const std::string& csv_file, size_t data_rows,
                        const std::vector<metrics::EpisodeMetrics>& episodes,
                        const nlohmann::ordered_json& expected, const std::string& source) {
  int64_t want = -1;
  try {
    want = expected.at("episodes").get<int64_t>();
  } catch (const std::exception& e) {
    return Status::error(source + ": expected \"episodes\" (an integer): " + e.what());
  }
  if (static_cast<int64_t>(data_rows) != want)
    return Status::error(
        csv_file + ": " + std::to_string(data_rows) + " evaluation episodes (the last row is row " +
        std::to_string(data_rows + 1) + "), but " + source + " says " + std::to_string(want) +
        (static_cast<int64_t>(data_rows) < want ? " (the file was cut)" : ""));
  if (!expected.contains("metrics") || !expected["metrics"].is_object())
    return Status::error(source + ": expected \"metrics\" (an object)");
  for (metrics::Metric m : metrics::all_metrics()) {
    const std::string name(metrics::metric_name(m));
    const auto it = expected["metrics"].find(name);
    if (it == expected["metrics"].end()) continue;  // a metric added after the run was written
    const auto& mean = it->find("mean");
    if (mean == it->end() || !mean->is_number())
      return Status::error(source + ": metric '" + name + "' has no finite mean");
    const double want_mean = mean->get<double>();
    const double got = metrics::summarize(metrics::metric_values(episodes, m)).mean;
    if (!(std::fabs(got - want_mean) <= 1e-12 * std::max(1.0, std::fabs(want_mean))))
      return Status::error(csv_file + ": the mean of column '" + name + "' is " +
                           std::to_string(got) + ", but " + source + " says " +
                           std::to_string(want_mean) + " (the file was changed)");
  }
  return Status::success();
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
  int episode_column = -1;
  for (size_t c = 0; c < csv.value().header.size(); ++c)
    if (csv.value().header[c] == "episode") episode_column = static_cast<int>(c);
  int row = 1;
  for (const auto& cells : csv.value().rows) {
    ++row;
    // Every cell is a finite number (episode and env_steps too, which no table shows).
    std::vector<double> values(cells.size());
    for (size_t c = 0; c < cells.size(); ++c)
      MF_RETURN_IF_ERROR(parse_cell(csv_file, row, cells[c], &values[c]));
    if (episode_column >= 0 && values[static_cast<size_t>(episode_column)] != row - 2)
      return Status::error(csv_file + ":" + std::to_string(row) + ": episode " +
                           cells[static_cast<size_t>(episode_column)] + ", expected " +
                           std::to_string(row - 2) + " (rows out of order or missing)");
    metrics::EpisodeMetrics e;
    for (metrics::Metric m : metrics::all_metrics())
      e.*metrics::metric_member(m) = values[static_cast<size_t>(column[static_cast<int>(m)])];
    run.eval.push_back(e);
  }
  if (run.eval.empty()) return Status::error(csv_file + ": no evaluation episodes");
  std::string source;
  auto expected = expected_evaluation(run_dir, tag, run.summary, &source);
  if (!expected.ok()) return expected.status();
  MF_RETURN_IF_ERROR(
      check_evaluation(csv_file, csv.value().rows.size(), run.eval, expected.value(), source));

  run.setting = setting_json(run.pipeline, run.run,
                             tag.empty() ? nlohmann::ordered_json() : expected.value());
  run.setting_hash = train::pipeline_hash(run.setting);
  return run;
}

nlohmann::ordered_json setting_json(const nlohmann::ordered_json& pipeline,
                                    const nlohmann::ordered_json& run,
                                    const nlohmann::ordered_json& tagged_eval) {
  nlohmann::ordered_json p = pipeline;
  if (p.is_object())
    for (const char* key : {"seed", "threads", "description"}) p.erase(key);
  nlohmann::ordered_json s = {{"pipeline", std::move(p)}};
  s["swap_at"] =
      run.is_object() && run.contains("swap_at") ? run["swap_at"] : nlohmann::ordered_json::array();
  if (tagged_eval.is_object())
    s["eval_set"] =
        tagged_eval.contains("set") ? tagged_eval["set"] : nlohmann::ordered_json::array();
  return s;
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

Result<std::vector<double>> landmark_spacing(const std::string& dir, const std::string& tag,
                                             size_t episodes) {
  const std::string file =
      dir + "/eval" + (tag.empty() ? std::string() : "-" + tag) + "-record.json";
  const std::string record_all = "marlflow eval " + dir + " --record " + std::to_string(episodes) +
                                 (tag.empty() ? "" : " --tag " + tag);
  auto replay = read_replay(dir, tag);
  if (!replay.ok()) return replay.status();
  if (replay.value().is_null())
    return Status::error(file + ": not found; the landmark layouts come from the replay of " +
                         "every evaluation episode (" + record_all + ")");
  const nlohmann::ordered_json& eps = replay.value().value("episodes", nlohmann::ordered_json());
  if (!eps.is_array() || eps.size() < episodes)
    return Status::error(file + ": " + std::to_string(eps.is_array() ? eps.size() : 0) +
                         " recorded episodes, the evaluation has " + std::to_string(episodes) +
                         " (" + record_all + ")");
  std::vector<double> spacing(episodes);
  for (size_t k = 0; k < episodes; ++k) {
    const std::string where = file + ": /episodes/" + std::to_string(k) + "/landmarks";
    const nlohmann::ordered_json& l = eps[k].value("landmarks", nlohmann::ordered_json());
    if (!l.is_array() || l.size() < 2)
      return Status::error(where + ": expected at least two [x, y] positions");
    double best = std::numeric_limits<double>::infinity();
    try {
      for (size_t a = 0; a < l.size(); ++a)
        for (size_t b = a + 1; b < l.size(); ++b) {
          const double dx = l[a].at(0).get<double>() - l[b].at(0).get<double>();
          const double dy = l[a].at(1).get<double>() - l[b].at(1).get<double>();
          best = std::min(best, std::sqrt(dx * dx + dy * dy));
        }
    } catch (const std::exception&) {
      return Status::error(where + ": expected [x, y] number pairs");
    }
    spacing[k] = best;
  }
  return spacing;
}

}  // namespace mf::report
