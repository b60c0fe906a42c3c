// report.html: one self-contained file (inline CSS, inline SVG figures, inline script; nothing
// fetched) with the results table, the figures, each run's exact pipeline, versions and machine
// facts (manifest.json), and an animated replay player per recorded label.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "base/status.h"
#include "tools/report/figures.h"
#include "tools/report/run_results.h"

namespace mf::report {

// One recorded evaluation (eval-record.json of `marlflow eval --record K`).
struct Replay {
  std::string label;
  uint64_t seed = 0;
  nlohmann::ordered_json record;
};

struct HtmlReportInputs {
  std::string title;
  nlohmann::ordered_json results;  // results_json()
  std::vector<LabelRuns> labels;   // pipelines and manifests of every run
  std::vector<Figure> figures;     // their SVG files are read and inlined
  std::vector<Replay> replays;
};

Result<std::string> render_report_html(const HtmlReportInputs& inputs);

// The replay player alone (marlflow replay RUN_DIR).
std::string render_replay_html(const std::string& title, const std::vector<Replay>& replays);

// The embedded files player.js and report.css (generated from tools/report/).
std::string_view asset(std::string_view name);

}  // namespace mf::report
