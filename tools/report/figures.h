// The comparison's figures, drawn by gnuplot (Debian's gnuplot-nox: its svg terminal and the
// cairo pngcairo terminal) from the result files: the script and data files are written beside
// each figure (FIGURE.gp, FIGURE.dat) so a user can restyle and redraw them.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "base/status.h"
#include "tools/report/run_results.h"

namespace mf::report {

struct Figure {
  std::string id;       // file stem: "fig7_1_shaped_return"
  std::string title;    // one line
  std::string caption;  // what is drawn: the statistic, the error bars or band, the smoothing
  std::string svg;      // path of the SVG
  std::string png;      // path of the PNG
};

struct FigureOptions {
  std::string gnuplot = "gnuplot";  // the executable (PATH lookup)
  int curve_window = 50;            // training episodes averaged per point of a training curve
};

// Every figure of a comparison, written into `out_dir` (made if missing):
//   fig7_1_shaped_return  bars per label: shaped return, mean of the per-seed means with its
//                         95% CI (results.json) as error bars;
//   fig7_2_landmarks_covered  the same for landmarks_covered (and landmarks_covered_tau);
//   fig7_3_raw_return_curve   raw_return over training episodes (metrics.csv), per label the
//                         mean over seeds of a window mean with a ± 1 std band over seeds;
//   coverage_curve, collision_curve  the same for landmarks_covered and collision_rate;
//   exploration_curriculum  for labels whose metrics.csv has them: entropy_coef,
//                         coverage_threshold and local_ratio over training.
// `results` is results_json()'s object; `labels` gives the run directories. Errors name the
// figure and quote gnuplot's stderr; a missing gnuplot says how to install it.
Result<std::vector<Figure>> write_comparison_figures(const nlohmann::ordered_json& results,
                                                     const std::vector<LabelRuns>& labels,
                                                     const std::string& out_dir,
                                                     const FigureOptions& options = {});

// marlflow sweep: per grid key, the metric's mean of seed means with its 95% CI against the
// key's values (in grid order), one series per combination of the other keys' values.
// `results` labels carry "grid"; `metrics` e.g. {"raw_return", "landmarks_covered_tau"}.
Result<std::vector<Figure>> write_sensitivity_figures(const nlohmann::ordered_json& results,
                                                      const std::vector<std::string>& metrics,
                                                      const std::string& out_dir,
                                                      const FigureOptions& options = {});

}  // namespace mf::report
