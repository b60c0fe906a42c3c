#include "tools/report/figures.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <sstream>

extern char** environ;

namespace mf::report {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::ordered_json;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Algorithm colours (colour-blind friendly, Okabe-Ito then Tableau), reference greys.
constexpr const char* kColours[] = {"#0072b2", "#e69f00", "#009e73", "#d55e00", "#cc79a7",
                                    "#56b4e9", "#8c564b", "#7b3294", "#bcbd22", "#17becf"};
constexpr const char* kGreys[] = {"#444444", "#888888", "#222222", "#666666"};
constexpr int kDashes[] = {2, 4, 5, 3};  // dash types of the reference lines
const char* colour(size_t i) {
  return kColours[i % (sizeof(kColours) / sizeof(kColours[0]))];
}
const char* grey(size_t i) {
  return kGreys[i % (sizeof(kGreys) / sizeof(kGreys[0]))];
}

// A number of a .dat file: full precision, NaN (gnuplot's missing value) when undefined.
std::string num(double v) {
  if (!std::isfinite(v)) return "NaN";
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.17g", v);
  return buf;
}

// A gnuplot string literal: single quotes (no escapes are interpreted), ' doubled.
std::string gp_str(std::string_view s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\'') out += '\'';
    if (c == '\n' || c == '\r') c = ' ';
    out += c;
  }
  return out + "'";
}

// A file stem: letters, digits, '_', '-' and '.'; anything else becomes '_'.
std::string file_stem(std::string s) {
  for (char& c : s)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.')) c = '_';
  return s;
}

// A one-line text for a .dat comment.
std::string comment_text(std::string s) {
  std::replace(s.begin(), s.end(), '\n', ' ');
  std::replace(s.begin(), s.end(), '\r', ' ');
  return s;
}

// The y-axis label of a metric, with its unit.
std::string axis_label(const std::string& metric) {
  static const std::map<std::string, std::string> labels = {
      {"raw_return", "raw return (per episode)"},
      {"team_return", "team return (per episode)"},
      {"shaped_return", "shaped return (per episode)"},
      {"min_landmark_distance", "min landmark distance (world units, last step)"},
      {"mean_landmark_distance", "mean landmark distance (world units, over steps)"},
      {"landmarks_covered", "landmarks covered (fraction, distance < 0.1)"},
      {"landmarks_covered_tau", "landmarks covered (fraction, distance < 0.15)"},
      {"collision_rate", "collision rate (per agent pair and step)"},
      {"collisions", "collisions (colliding pair-steps per episode)"},
      {"env_steps", "env steps"},
      {"train_s", "training time (s)"},
      {"env_steps_per_s", "throughput (env steps / s)"},
      {"entropy_coef", "entropy coefficient"},
      {"coverage_threshold", "coverage threshold (world units)"},
      {"local_ratio", "local ratio (lambda)"},
  };
  auto it = labels.find(metric);
  return it == labels.end() ? metric : it->second;
}

// What a metric measures, for captions ("" when unknown).
std::string definition(const std::string& metric) {
  static const std::map<std::string, std::string> d = {
      {"raw_return", "per episode, the sum over steps of the agents' mean reward at lambda = 0.5"},
      {"team_return", "per episode, the sum over steps of the agents' summed reward"},
      {"shaped_return", "per episode, the sum over steps of the agents' mean shaped reward"},
      {"landmarks_covered", "the fraction of landmarks with an agent within 0.1 at the last step"},
      {"landmarks_covered_tau",
       "the fraction of landmarks with an agent within 0.15 at the last step"},
      {"collision_rate", "colliding agent pairs per pair of agents, averaged over steps"},
      {"min_landmark_distance", "per landmark the nearest agent's distance at the last step"},
  };
  auto it = d.find(metric);
  return it == d.end() ? std::string() : " (" + it->second + ")";
}

// A metric's name in prose: "raw return".
std::string prose(std::string metric) {
  std::replace(metric.begin(), metric.end(), '_', ' ');
  return metric;
}

std::string capitalised(std::string s) {
  if (!s.empty()) s[0] = static_cast<char>(std::toupper(static_cast<unsigned char>(s[0])));
  return s;
}

Status write_file(const fs::path& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) return Status::error(path.string() + ": cannot write");
  f << text;
  f.close();
  if (!f) return Status::error(path.string() + ": write failed");
  return Status::success();
}

std::string read_text(const fs::path& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// ---------------------------------------------------------------------------------------------
// gnuplot

constexpr const char* kInstallHint = "install Debian's gnuplot-nox (bash tools/setup.sh does)";

// Runs `gnuplot ID.gp` in `dir` (no shell), its stderr in ID.log (removed when empty).
Status run_gnuplot(const std::string& gnuplot, const fs::path& dir, const std::string& id) {
  const std::string script = id + ".gp";
  const std::string log = id + ".log";
  const std::string not_found =
      "gnuplot not found (options.gnuplot = " + gnuplot + "): " + kInstallHint;
  posix_spawn_file_actions_t actions;
  if (posix_spawn_file_actions_init(&actions) != 0)
    return Status::error("cannot run gnuplot (posix_spawn_file_actions_init)");
  std::unique_ptr<posix_spawn_file_actions_t, int (*)(posix_spawn_file_actions_t*)> guard(
      &actions, posix_spawn_file_actions_destroy);
  const std::string dir_s = dir.string();
  if (posix_spawn_file_actions_addchdir_np(&actions, dir_s.c_str()) != 0 ||
      posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0) != 0 ||
      posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0) != 0 ||
      posix_spawn_file_actions_addopen(&actions, 2, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC,
                                       0644) != 0)
    return Status::error("cannot run gnuplot (file actions)");
  std::string arg0 = gnuplot, arg1 = script;
  char* argv[] = {arg0.data(), arg1.data(), nullptr};
  pid_t pid = 0;
  const int rc = posix_spawnp(&pid, gnuplot.c_str(), &actions, nullptr, argv, environ);
  if (rc == ENOENT || rc == EACCES || rc == ENOTDIR || rc == ENOEXEC)
    return Status::error(not_found);
  if (rc != 0) return Status::error("cannot run " + gnuplot + ": " + std::strerror(rc));
  int status = 0;
  while (waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) return Status::error(std::string("waitpid: ") + std::strerror(errno));
  }
  const fs::path log_path = dir / log;
  std::string err = read_text(log_path);
  if (WIFEXITED(status) && WEXITSTATUS(status) == 127) return Status::error(not_found);
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    const std::string how = WIFEXITED(status)
                                ? "exited with status " + std::to_string(WEXITSTATUS(status))
                                : "was killed by signal " + std::to_string(WTERMSIG(status));
    if (err.size() > 4000) err = "..." + err.substr(err.size() - 4000);
    while (!err.empty() && (err.back() == '\n' || err.back() == ' ')) err.pop_back();
    return Status::error("gnuplot " + how + " on " + (dir / script).string() + ": " +
                         (err.empty() ? std::string("(no stderr)") : err));
  }
  std::error_code ec;
  if (err.empty()) fs::remove(log_path, ec);
  for (const char* ext : {".svg", ".png"})
    if (!fs::exists(dir / (id + ext)))
      return Status::error("gnuplot wrote no " + id + ext +
                           (err.empty() ? std::string() : ": " + err));
  return Status::success();
}

// The script around a figure's drawing commands: the settings, then the drawing once per output
// (the SVG, then the PNG).
std::string script(const std::string& id, const std::string& title, const std::string& settings,
                   const std::string& draw) {
  std::string s;
  s += "# " + id + ": " + comment_text(title) + "\n";
  s += "# Written by marlflow (tools/report/figures.cc) with its data " + id +
       ".dat; restyle and redraw\n# with: cd into this directory, then gnuplot " + id + ".gp\n\n";
  s += "set encoding utf8\n";
  s += "set datafile missing 'NaN'\n";
  s += settings;
  s += "\n# The same drawing into both outputs.\n";
  s += "do for [out = 1:2] {\n";
  s += "  if (out == 1) {\n";
  s += "    set terminal svg size 800,500 fixed font 'sans,12' noenhanced background rgb 'white'\n";
  s += "    set output " + gp_str(id + ".svg") + "\n";
  s += "  } else {\n";
  s += "    set terminal pngcairo size 1000,625 font 'sans,12' noenhanced background rgb 'white'\n";
  s += "    set output " + gp_str(id + ".png") + "\n";
  s += "  }\n";
  std::istringstream lines(draw);
  for (std::string line; std::getline(lines, line);) s += "  " + line + "\n";
  s += "  unset output\n";
  s += "}\n";
  return s;
}

// Categorical x tics at 0, 1, ... labelled by `names`; rotated when many or long.
std::string categorical_xtics(const std::vector<std::string>& names) {
  std::string s = "set xtics (";
  size_t longest = 0;
  for (size_t i = 0; i < names.size(); ++i) {
    s += (i ? ", " : "") + gp_str(names[i]) + " " + std::to_string(i);
    longest = std::max(longest, names[i].size());
  }
  s += ")\nset xtics nomirror scale 0\n";
  if (names.size() > 6 || (names.size() > 3 && longest > 14) || longest > 30)
    s += "set xtics rotate by 30 right\n";
  char range[64];
  std::snprintf(range, sizeof(range), "set xrange [-0.6:%.6g]\n", double(names.size()) - 0.4);
  s += range;
  return s;
}

Status emit(const std::string& gnuplot, const fs::path& dir, Figure& fig, const std::string& dat,
            const std::string& gp) {
  MF_RETURN_IF_ERROR(write_file(dir / (fig.id + ".dat"), dat));
  MF_RETURN_IF_ERROR(write_file(dir / (fig.id + ".gp"), gp));
  MF_RETURN_IF_ERROR(run_gnuplot(gnuplot, dir, fig.id));
  fig.svg = (dir / (fig.id + ".svg")).string();
  fig.png = (dir / (fig.id + ".png")).string();
  return Status::success();
}

// ---------------------------------------------------------------------------------------------
// results.json

struct Stat {
  double mean = kNaN, lo = kNaN, hi = kNaN;
  int seeds = 0;
};

double number_or_nan(const json& j, const char* key) {
  auto it = j.find(key);
  if (it == j.end() || !it->is_number()) return kNaN;
  return it->get<double>();
}

Result<Stat> label_stat(const json& label, const std::string& metric) {
  const std::string name = label.value("label", std::string("?"));
  auto metrics = label.find("metrics");
  if (metrics == label.end() || !metrics->is_object() || !metrics->contains(metric))
    return Status::error("results.json: label '" + name + "' has no metric '" + metric + "'");
  const json& m = (*metrics)[metric];
  Stat s;
  s.mean = number_or_nan(m, "seed_mean");
  s.lo = number_or_nan(m, "ci95_low");
  s.hi = number_or_nan(m, "ci95_high");
  if (m.contains("seeds") && m["seeds"].is_number()) s.seeds = m["seeds"].get<int>();
  return s;
}

Result<std::vector<const json*>> result_labels(const json& results) {
  if (!results.is_object() || !results.contains("labels") || !results["labels"].is_array())
    return Status::error("results.json: expected an object with a \"labels\" array");
  std::vector<const json*> out;
  for (const json& l : results["labels"]) {
    if (!l.is_object() || !l.contains("label") || !l["label"].is_string())
      return Status::error("results.json: every label needs a \"label\" string");
    out.push_back(&l);
  }
  return out;
}

bool is_reference(const json& label) {
  auto it = label.find("reference");
  return it != label.end() && it->is_boolean() && it->get<bool>();
}

// ---------------------------------------------------------------------------------------------
// Training curves

// Training logs, each read once.
class Logs {
 public:
  Result<const TrainingLog*> get(const std::string& dir) {
    auto it = logs_.find(dir);
    if (it != logs_.end()) return &it->second;
    auto log = read_training_log(dir);
    if (!log.ok())
      return Status::error("run " + dir + ": " + log.status().message() +
                           " (the training curves need each run's metrics.csv)");
    return &logs_.emplace(dir, std::move(log.value())).first->second;
  }

 private:
  std::map<std::string, TrainingLog> logs_;
};

struct Curve {
  std::vector<double> episode, mean, std;
  size_t seeds = 0, window = 0, rows = 0;
  bool prefix = false;  // the runs had different row counts: their common prefix
};

// The windowed curve of `column` over the label's runs; nullopt-like empty when `optional` and
// a run lacks the column.
Result<Curve> label_curve(Logs& logs, const LabelRuns& label, const std::string& column,
                          int curve_window, bool optional, bool* missing) {
  if (missing) *missing = false;
  if (label.runs.empty())
    return Status::error("label '" + label.label + "' has no runs (the training curves need them)");
  std::vector<const std::vector<double>*> cols;
  size_t rows = std::numeric_limits<size_t>::max(), max_rows = 0;
  for (const RunRecord& run : label.runs) {
    auto log = logs.get(run.dir);
    if (!log.ok()) return log.status();
    const std::vector<double>* col = log.value()->column(column);
    if (!col) {
      if (optional) {
        *missing = true;
        return Curve{};
      }
      return Status::error("run " + run.dir + ": metrics.csv has no column '" + column + "'");
    }
    cols.push_back(col);
    rows = std::min(rows, col->size());
    max_rows = std::max(max_rows, col->size());
  }
  if (rows == 0)
    return Status::error("run " + label.runs.front().dir + ": metrics.csv has no rows");
  Curve c;
  c.seeds = cols.size();
  c.rows = rows;
  c.prefix = max_rows != rows;
  c.window = std::min(static_cast<size_t>(std::max(curve_window, 1)), rows);
  const size_t windows = rows / c.window;
  std::vector<double> means(cols.size());
  for (size_t w = 0; w < windows; ++w) {
    for (size_t s = 0; s < cols.size(); ++s) {
      double sum = 0.0;
      for (size_t r = w * c.window; r < (w + 1) * c.window; ++r) sum += (*cols[s])[r];
      means[s] = sum / static_cast<double>(c.window);
    }
    double m = 0.0;
    for (double v : means) m += v;
    m /= static_cast<double>(means.size());
    double sd = kNaN;
    if (means.size() > 1) {
      double ss = 0.0;
      for (double v : means) ss += (v - m) * (v - m);
      sd = std::sqrt(ss / static_cast<double>(means.size() - 1));
    }
    c.episode.push_back(static_cast<double>((w + 1) * c.window));
    c.mean.push_back(m);
    c.std.push_back(sd);
  }
  return c;
}

struct CurveFigureSpec {
  std::string id, column, title;
  bool nonnegative = false;  // a fraction or a rate: the y axis starts at 0
};

const LabelRuns* find_runs(const std::vector<LabelRuns>& labels, const std::string& name) {
  for (const LabelRuns& l : labels)
    if (l.label == name) return &l;
  return nullptr;
}

// One data block of a curve: "episode mean std mean-std mean+std".
std::string curve_block(const std::string& heading, const Curve& c) {
  std::string s = "# " + comment_text(heading) + "\n";
  for (size_t i = 0; i < c.episode.size(); ++i)
    s += num(c.episode[i]) + " " + num(c.mean[i]) + " " + num(c.std[i]) + " " +
         num(c.mean[i] - c.std[i]) + " " + num(c.mean[i] + c.std[i]) + "\n";
  return s;
}

std::string block_separator() {
  return "\n\n";
}

std::string window_text(const std::vector<size_t>& windows) {
  std::vector<size_t> w = windows;
  std::sort(w.begin(), w.end());
  w.erase(std::unique(w.begin(), w.end()), w.end());
  std::string s;
  for (size_t i = 0; i < w.size(); ++i) s += (i ? " / " : "") + std::to_string(w[i]);
  return s;
}

Status curve_figure(const std::vector<const json*>& res, const std::vector<LabelRuns>& labels,
                    Logs& logs, const CurveFigureSpec& spec, const fs::path& dir,
                    const FigureOptions& options, std::vector<Figure>& out) {
  auto fail = [&](const Status& s) { return s.with_prefix("figure " + spec.id); };
  std::string dat = "# " + spec.id + ": " + spec.title + "\n";
  dat += "# Blocks (gnuplot index): per label the mean over seeds of each seed's window mean of " +
         spec.column + " in metrics.csv,\n# then per reference label its evaluation seed_mean.\n";
  dat +=
      "# Label columns: episode (the window's last training episode), mean, std (sample std "
      "over seeds),\n# mean-std, mean+std. Reference columns: episode, seed_mean.\n";
  std::string blocks;
  std::string bands, lines, refs;
  int index = 0;
  size_t algo = 0, nref = 0;
  double xmin = kNaN, xmax = kNaN;
  std::vector<size_t> windows;
  std::vector<std::string> single_seed, prefix;
  std::vector<std::pair<std::string, double>> references;
  for (const json* l : res) {
    const std::string name = (*l)["label"].get<std::string>();
    if (is_reference(*l)) {
      auto st = label_stat(*l, spec.column);
      if (!st.ok()) return fail(st.status());
      references.emplace_back(name, st.value().mean);
      continue;
    }
    const LabelRuns* runs = find_runs(labels, name);
    if (!runs) return fail(Status::error("label '" + name + "' of results.json has no runs given"));
    auto curve = label_curve(logs, *runs, spec.column, options.curve_window, false, nullptr);
    if (!curve.ok()) return fail(curve.status().with_prefix("label '" + name + "'"));
    const Curve& c = curve.value();
    windows.push_back(c.window);
    if (c.seeds < 2) single_seed.push_back(name);
    if (c.prefix) prefix.push_back(name + " (" + std::to_string(c.rows) + " episodes)");
    if (!c.episode.empty()) {
      xmin = std::isnan(xmin) ? c.episode.front() : std::min(xmin, c.episode.front());
      xmax = std::isnan(xmax) ? c.episode.back() : std::max(xmax, c.episode.back());
    }
    if (index) blocks += block_separator();
    blocks += curve_block("index " + std::to_string(index) + ": label " + name + ", " +
                              std::to_string(c.seeds) + " seeds, window " +
                              std::to_string(c.window) + " episodes",
                          c);
    const std::string idx = std::to_string(index);
    if (c.seeds > 1)
      bands += gp_str(spec.id + ".dat") + " index " + idx +
               " using 1:4:5 with filledcurves fs transparent solid 0.2 noborder lc rgb '" +
               colour(algo) + "' notitle, \\\n";
    lines += gp_str(spec.id + ".dat") + " index " + idx + " using 1:2 with lines lw 2 lc rgb '" +
             colour(algo) + "' title " + gp_str(name) + ", \\\n";
    ++index;
    ++algo;
  }
  if (algo == 0) return Status::success();  // only reference rows: no curves to draw
  if (xmin == xmax) xmax = xmin + 1;
  for (const auto& [name, value] : references) {
    blocks += block_separator();
    blocks += "# index " + std::to_string(index) + ": reference " + comment_text(name) +
              ", evaluation seed_mean\n";
    blocks += num(xmin) + " " + num(value) + "\n" + num(xmax) + " " + num(value) + "\n";
    refs += gp_str(spec.id + ".dat") + " index " + std::to_string(index) +
            " using 1:2 with lines dt " + std::to_string(kDashes[nref % 4]) + " lw 1.5 lc rgb '" +
            grey(nref) + "' title " + gp_str(name + " (reference, evaluation)") + ", \\\n";
    ++index;
    ++nref;
  }
  dat += blocks;
  std::string plot = bands + lines + refs;
  plot.erase(plot.size() - 4);  // the last ", \\\n"
  std::string settings;
  settings += "set title " + gp_str(spec.title) + "\n";
  settings += "set xlabel 'training episode'\n";
  settings += "set ylabel " + gp_str(axis_label(spec.column)) + "\n";
  settings += "set grid\nset key outside below center horizontal noenhanced width 2 height 1.5\n";
  settings += "set xrange [0:" + num(xmax) + "]\n";
  if (spec.nonnegative) settings += "set yrange [0:*]\n";
  Figure fig;
  fig.id = spec.id;
  fig.title = spec.title;
  fig.caption = capitalised(prose(spec.column)) + definition(spec.column) +
                " over training episodes (metrics.csv): per label, the mean "
                "over its seeds of each seed's mean over consecutive windows of " +
                window_text(windows) +
                " training episodes (full windows only), drawn at the window's last episode, "
                "with a band of ± 1 sample std over seeds.";
  if (!single_seed.empty()) {
    fig.caption += " No band for";
    for (size_t i = 0; i < single_seed.size(); ++i)
      fig.caption += (i ? ", " : " ") + single_seed[i];
    fig.caption += " (one seed).";
  }
  if (!prefix.empty()) {
    fig.caption += " Runs of different lengths are cut to their common prefix:";
    for (size_t i = 0; i < prefix.size(); ++i) fig.caption += (i ? ", " : " ") + prefix[i];
    fig.caption += ".";
  }
  if (nref) fig.caption += " Grey dashed lines: the evaluation mean of each reference policy.";
  MF_RETURN_IF_ERROR(fail(emit(options.gnuplot, dir, fig, dat,
                               script(spec.id, spec.title, settings, "plot " + plot + "\n"))));
  out.push_back(std::move(fig));
  return Status::success();
}

// entropy_coef (labels that log it), then coverage_threshold and local_ratio (labels that log
// them), one panel each group.
Status exploration_figure(const std::vector<const json*>& res, const std::vector<LabelRuns>& labels,
                          Logs& logs, const fs::path& dir, const FigureOptions& options,
                          std::vector<Figure>& out) {
  const std::string id = "exploration_curriculum";
  auto fail = [&](const Status& s) { return s.with_prefix("figure " + id); };
  std::string blocks;
  std::string entropy_plot, curriculum_plot;
  int index = 0;
  size_t algo = 0, longest = 0;
  double xmax = 0;
  std::vector<size_t> windows;
  for (const json* l : res) {
    if (is_reference(*l)) continue;
    const std::string name = (*l)["label"].get<std::string>();
    const LabelRuns* runs = find_runs(labels, name);
    if (!runs) return fail(Status::error("label '" + name + "' of results.json has no runs given"));
    bool named = false;  // the label's name is in the curriculum panel's key
    for (const char* column : {"entropy_coef", "coverage_threshold", "local_ratio"}) {
      bool missing = false;
      auto curve = label_curve(logs, *runs, column, options.curve_window, true, &missing);
      if (!curve.ok()) return fail(curve.status().with_prefix("label '" + name + "'"));
      if (missing || curve.value().episode.empty()) continue;
      const Curve& c = curve.value();
      windows.push_back(c.window);
      xmax = std::max(xmax, c.episode.back());
      if (index) blocks += block_separator();
      blocks += curve_block("index " + std::to_string(index) + ": label " + name + ", " + column +
                                ", " + std::to_string(c.seeds) + " seeds, window " +
                                std::to_string(c.window) + " episodes",
                            c);
      const std::string entry = gp_str(id + ".dat") + " index " + std::to_string(index) +
                                " using 1:2 with lines lw 2 dt " +
                                (std::string(column) == "local_ratio" ? "2" : "1") + " lc rgb '" +
                                colour(algo) + "' ";
      longest = std::max(longest, name.size());
      if (std::string(column) == "entropy_coef") {
        entropy_plot += entry + "title " + gp_str(name) + ", \\\n";
      } else {
        curriculum_plot +=
            entry + (named ? std::string("notitle") : "title " + gp_str(name)) + ", \\\n";
        named = true;
      }
      ++index;
    }
    ++algo;
  }
  if (index == 0) return Status::success();  // no label logs any of them: no figure
  std::string dat = "# " + id +
                    ": the exploration and curriculum schedules over training (metrics.csv)\n"
                    "# Blocks (gnuplot index): per label and column the mean over seeds of each "
                    "seed's window mean.\n"
                    "# Columns: episode (the window's last training episode), mean, std (sample "
                    "std over seeds),\n# mean-std, mean+std.\n" +
                    blocks;
  const std::string title = "Exploration and curriculum schedules during training";
  std::string settings = "set grid\nset key outside right top vertical noenhanced\n";
  settings += "set xrange [0:" + num(xmax) + "]\n";
  // The same margins for both panels (the key in the right one), so their x axes line up.
  const char* kCoverageKey = "coverage threshold (solid)";
  const char* kRatioKey = "local ratio (dashed)";
  longest = std::max(longest, std::strlen(kCoverageKey));
  settings += "set lmargin 12\nset rmargin " + std::to_string(longest + 8) + "\n";
  std::string draw;
  const bool both = !entropy_plot.empty() && !curriculum_plot.empty();
  auto strip = [](std::string p) {
    p.erase(p.size() - 4);
    return p;
  };
  if (both) draw += "set multiplot layout 2,1 title " + gp_str(title) + "\n";
  if (!entropy_plot.empty()) {
    if (!both) draw += "set title " + gp_str(title) + "\n";
    draw += std::string(both ? "set xlabel ''\n" : "set xlabel 'training episode'\n") +
            "set ylabel 'entropy coefficient'\n";
    draw += "plot " + strip(entropy_plot) + "\n";
  }
  if (!curriculum_plot.empty()) {
    if (!both) draw += "set title " + gp_str(title) + "\n";
    draw += "set xlabel 'training episode'\nset ylabel 'threshold / ratio'\n";
    draw += "plot " + curriculum_plot + "     keyentry with lines lw 2 dt 1 lc rgb 'black' title " +
            gp_str(kCoverageKey) +
            ", \\\n     keyentry with lines lw 2 dt 2 lc rgb 'black' title " + gp_str(kRatioKey) +
            "\n";
  }
  if (both) draw += "unset multiplot\n";
  Figure fig;
  fig.id = id;
  fig.title = title;
  fig.caption =
      "The schedules logged in metrics.csv, per label the mean over seeds of each "
      "seed's mean over consecutive windows of " +
      window_text(windows) + " training episodes: ";
  if (!entropy_plot.empty())
    fig.caption += "the entropy coefficient (labels that log entropy_coef)";
  if (both) fig.caption += "; below, ";
  if (!curriculum_plot.empty())
    fig.caption +=
        "the curriculum's coverage threshold (solid, world units) and local ratio (dashed)";
  fig.caption += ". Labels without these columns are not drawn.";
  MF_RETURN_IF_ERROR(fail(emit(options.gnuplot, dir, fig, dat, script(id, title, settings, draw))));
  out.push_back(std::move(fig));
  return Status::success();
}

// ---------------------------------------------------------------------------------------------
// Bars

Status bar_figure(const std::vector<const json*>& res, const fs::path& dir,
                  const FigureOptions& options, std::vector<Figure>& out) {
  const std::string id = "fig7_1_shaped_return";
  const std::string title = "Shaped return at evaluation";
  auto fail = [&](const Status& s) { return s.with_prefix("figure " + id); };
  std::vector<std::string> names;
  std::string dat = "# " + id + ": " + title + " (results.json)\n";
  dat +=
      "# Columns: x (label position), seed_mean, ci95_low, ci95_high, reference (1 = a "
      "reference policy).\n# NaN: undefined (one seed: no CI).\n# Labels by position:";
  std::string rows;
  std::vector<std::string> no_ci;
  bool any_ref = false, any_algo = false;
  for (size_t i = 0; i < res.size(); ++i) {
    const std::string name = (*res[i])["label"].get<std::string>();
    names.push_back(name);
    auto st = label_stat(*res[i], "shaped_return");
    if (!st.ok()) return fail(st.status());
    const bool ref = is_reference(*res[i]);
    (ref ? any_ref : any_algo) = true;
    if (std::isnan(st.value().lo) || std::isnan(st.value().hi)) no_ci.push_back(name);
    dat += " " + std::to_string(i) + " = " + comment_text(name) + (i + 1 < res.size() ? "," : "");
    rows += std::to_string(i) + " " + num(st.value().mean) + " " + num(st.value().lo) + " " +
            num(st.value().hi) + " " + (ref ? "1" : "0") + "\n";
  }
  dat += "\n" + rows;
  std::string settings = "set title " + gp_str(title) + "\n";
  settings += categorical_xtics(names);
  settings += "set ylabel " + gp_str(axis_label("shaped_return")) + "\n";
  settings += "set grid ytics\nset style fill solid 0.85 border rgb '#333333'\nset boxwidth 0.6\n";
  settings += "set key outside top center horizontal noenhanced\n";
  const std::string d = gp_str(id + ".dat");
  std::string plot = "plot ";
  if (any_algo)
    plot += d + " using 1:(column(5) == 0 ? column(2) : NaN) with boxes lc rgb '" +
            std::string(colour(0)) + "' title 'algorithm: mean of the seed means', \\\n     ";
  if (any_ref)
    plot += d + " using 1:(column(5) == 1 ? column(2) : NaN) with boxes lc rgb '#aaaaaa' " +
            "title 'reference policy', \\\n     ";
  plot += d + " using 1:2:3:4 with yerrorbars lc rgb 'black' lw 1.5 pt 7 ps 0.6 " +
          "title '95% CI of the seed mean (Student t)'\n";
  Figure fig;
  fig.id = id;
  fig.title = title;
  fig.caption = "Shaped return" + definition("shaped_return") +
                " over evaluation episodes: per label the mean of the per-seed "
                "means, with the Student-t 95% confidence interval over seeds as error bars; "
                "reference policies in grey.";
  if (!no_ci.empty()) {
    fig.caption += " No error bar for";
    for (size_t i = 0; i < no_ci.size(); ++i) fig.caption += (i ? ", " : " ") + no_ci[i];
    fig.caption += " (one seed: the CI is undefined).";
  }
  MF_RETURN_IF_ERROR(fail(emit(options.gnuplot, dir, fig, dat, script(id, title, settings, plot))));
  out.push_back(std::move(fig));
  return Status::success();
}

Status coverage_bars(const std::vector<const json*>& res, const fs::path& dir,
                     const FigureOptions& options, std::vector<Figure>& out) {
  const std::string id = "fig7_2_landmarks_covered";
  const std::string title = "Landmarks covered at evaluation";
  auto fail = [&](const Status& s) { return s.with_prefix("figure " + id); };
  std::vector<std::string> names;
  std::string dat = "# " + id + ": " + title + " (results.json)\n";
  dat +=
      "# Columns: x (label position), landmarks_covered seed_mean, ci95_low, ci95_high, "
      "landmarks_covered_tau\n# seed_mean, ci95_low, ci95_high, reference (1 = a reference "
      "policy). NaN: undefined (one seed: no CI).\n# Labels by position:";
  std::string rows;
  std::vector<std::string> no_ci;
  bool any_ref = false, any_algo = false;
  for (size_t i = 0; i < res.size(); ++i) {
    const std::string name = (*res[i])["label"].get<std::string>();
    names.push_back(name);
    auto cov = label_stat(*res[i], "landmarks_covered");
    if (!cov.ok()) return fail(cov.status());
    auto tau = label_stat(*res[i], "landmarks_covered_tau");
    if (!tau.ok()) return fail(tau.status());
    const bool ref = is_reference(*res[i]);
    (ref ? any_ref : any_algo) = true;
    if (std::isnan(cov.value().lo) || std::isnan(tau.value().lo)) no_ci.push_back(name);
    dat += " " + std::to_string(i) + " = " + comment_text(name) + (i + 1 < res.size() ? "," : "");
    rows += std::to_string(i) + " " + num(cov.value().mean) + " " + num(cov.value().lo) + " " +
            num(cov.value().hi) + " " + num(tau.value().mean) + " " + num(tau.value().lo) + " " +
            num(tau.value().hi) + " " + (ref ? "1" : "0") + "\n";
  }
  dat += "\n" + rows;
  std::string settings = "set title " + gp_str(title) + "\n";
  settings += categorical_xtics(names);
  settings += "set ylabel 'landmarks covered (fraction of landmarks, last step)'\n";
  settings += "set yrange [0:*]\n";
  settings += "set grid ytics\nset style fill solid 0.85 border rgb '#333333'\nset boxwidth 0.36\n";
  settings += "set key outside top center horizontal noenhanced\n";
  const std::string d = gp_str(id + ".dat");
  std::string plot = "plot ";
  auto boxes = [&](const char* x, int col, int ref, const std::string& colour_,
                   const std::string& t) {
    plot += d + " using (column(1)" + x + "):(column(8) == " + std::to_string(ref) + " ? column(" +
            std::to_string(col) + ") : NaN) with boxes lc rgb '" + colour_ + "' title " +
            gp_str(t) + ", \\\n     ";
  };
  if (any_algo) {
    boxes(" - 0.19", 2, 0, colour(0), "distance < 0.1");
    boxes(" + 0.19", 5, 0, colour(1), "distance < 0.15 (tau)");
  }
  if (any_ref) {
    boxes(" - 0.19", 2, 1, "#666666", "reference, < 0.1");
    boxes(" + 0.19", 5, 1, "#bbbbbb", "reference, < 0.15");
  }
  plot += d + " using (column(1) - 0.19):2:3:4 with yerrorbars lc rgb 'black' lw 1.5 pt 7 ps 0.6 " +
          "title '95% CI of the seed mean', \\\n     ";
  plot += d + " using (column(1) + 0.19):5:6:7 with yerrorbars lc rgb 'black' lw 1.5 pt 7 ps 0.6 " +
          "notitle\n";
  Figure fig;
  fig.id = id;
  fig.title = title;
  fig.caption =
      "Fraction of landmarks covered at the last step of an evaluation episode "
      "(an agent within 0.1, and within tau = 0.15): per label the mean of the "
      "per-seed means, with the Student-t 95% confidence interval over seeds as error "
      "bars; reference policies in grey.";
  if (!no_ci.empty()) {
    fig.caption += " No error bar for";
    for (size_t i = 0; i < no_ci.size(); ++i) fig.caption += (i ? ", " : " ") + no_ci[i];
    fig.caption += " (one seed: the CI is undefined).";
  }
  MF_RETURN_IF_ERROR(fail(emit(options.gnuplot, dir, fig, dat, script(id, title, settings, plot))));
  out.push_back(std::move(fig));
  return Status::success();
}

Status make_dir(const fs::path& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir))
    return Status::error(dir.string() + ": cannot make the figures directory" +
                         (ec ? ": " + ec.message() : std::string()));
  return Status::success();
}

// A grid value as tic text: strings bare, numbers and others as JSON.
std::string value_text(const json& v) {
  if (v.is_string()) return v.get<std::string>();
  if (v.is_null()) return "(none)";
  return v.dump();
}

}  // namespace

Result<std::vector<Figure>> write_comparison_figures(const nlohmann::ordered_json& results,
                                                     const std::vector<LabelRuns>& labels,
                                                     const std::string& out_dir,
                                                     const FigureOptions& options) {
  auto res = result_labels(results);
  if (!res.ok()) return res.status();
  const fs::path dir(out_dir);
  MF_RETURN_IF_ERROR(make_dir(dir));
  std::vector<Figure> out;
  Logs logs;
  MF_RETURN_IF_ERROR(bar_figure(res.value(), dir, options, out));
  MF_RETURN_IF_ERROR(coverage_bars(res.value(), dir, options, out));
  const CurveFigureSpec curves[] = {
      {"fig7_3_raw_return_curve", "raw_return", "Raw return during training", false},
      {"coverage_curve", "landmarks_covered", "Landmarks covered during training", true},
      {"collision_curve", "collision_rate", "Collision rate during training", true},
  };
  for (const CurveFigureSpec& spec : curves)
    MF_RETURN_IF_ERROR(curve_figure(res.value(), labels, logs, spec, dir, options, out));
  MF_RETURN_IF_ERROR(exploration_figure(res.value(), labels, logs, dir, options, out));
  return out;
}

Result<std::vector<Figure>> write_sensitivity_figures(const nlohmann::ordered_json& results,
                                                      const std::vector<std::string>& metrics,
                                                      const std::string& out_dir,
                                                      const FigureOptions& options) {
  auto res = result_labels(results);
  if (!res.ok()) return res.status();
  // The labels of the sweep (those with a grid) and the grid keys in order of first appearance.
  std::vector<const json*> points;
  std::vector<std::string> keys;
  for (const json* l : res.value()) {
    auto g = l->find("grid");
    if (g == l->end() || !g->is_object()) continue;
    points.push_back(l);
    for (const auto& [k, v] : g->items())
      if (std::find(keys.begin(), keys.end(), k) == keys.end()) keys.push_back(k);
  }
  const fs::path dir(out_dir);
  MF_RETURN_IF_ERROR(make_dir(dir));
  auto grid_value = [](const json* l, const std::string& key) {
    const json& g = (*l)["grid"];
    return g.contains(key) ? g[key] : json();
  };
  std::vector<Figure> out;
  for (const std::string& key : keys) {
    std::vector<json> values;
    for (const json* p : points) {
      json v = grid_value(p, key);
      if (std::find(values.begin(), values.end(), v) == values.end()) values.push_back(v);
    }
    if (values.size() < 2) continue;
    // Series: the combinations of the other keys' values, in order of first appearance.
    std::vector<std::string> series;
    std::vector<std::vector<const json*>> series_points;  // [series][value position]
    for (const json* p : points) {
      std::string name;
      for (const std::string& k : keys) {
        if (k == key) continue;
        name += (name.empty() ? "" : ", ") + k + "=" + value_text(grid_value(p, k));
      }
      size_t s = std::find(series.begin(), series.end(), name) - series.begin();
      if (s == series.size()) {
        series.push_back(name);
        series_points.emplace_back(values.size(), nullptr);
      }
      const size_t x = std::find(values.begin(), values.end(), grid_value(p, key)) - values.begin();
      if (series_points[s][x])
        return Status::error("sensitivity: labels '" +
                             (*series_points[s][x])["label"].get<std::string>() + "' and '" +
                             (*p)["label"].get<std::string>() + "' have the same grid point");
      series_points[s][x] = p;
    }
    std::vector<std::string> tics;
    for (const json& v : values) tics.push_back(value_text(v));
    for (const std::string& metric : metrics) {
      Figure fig;
      fig.id = file_stem("sensitivity_" + key + "_" + metric);
      fig.title = "Sensitivity of " + prose(metric) + " to " + key;
      auto fail = [&](const Status& s) { return s.with_prefix("figure " + fig.id); };
      std::string dat = "# " + fig.id + ": " + comment_text(fig.title) + " (results.json)\n";
      dat += "# Blocks (gnuplot index): one per series (combination of the other grid keys).\n";
      dat += "# Columns: x (position of the value of " + comment_text(key) +
             ", dodged per series), seed_mean, ci95_low, ci95_high, position.\n";
      dat += "# Values by position:";
      for (size_t i = 0; i < tics.size(); ++i)
        dat += " " + std::to_string(i) + " = " + comment_text(tics[i]) +
               (i + 1 < tics.size() ? "," : "");
      dat += "\n";
      std::string plot;
      const double spread = series.size() > 1 ? std::min(0.3, 0.08 * double(series.size())) : 0.0;
      for (size_t s = 0; s < series.size(); ++s) {
        if (s) dat += block_separator();
        dat += "# index " + std::to_string(s) + ": " +
               comment_text(series[s].empty() ? "all" : series[s]) + "\n";
        const double dx =
            series.size() > 1 ? -spread / 2 + spread * double(s) / double(series.size() - 1) : 0.0;
        for (size_t x = 0; x < values.size(); ++x) {
          const json* p = series_points[s][x];
          Stat st;
          if (p) {
            auto r = label_stat(*p, metric);
            if (!r.ok()) return fail(r.status());
            st = r.value();
          }
          dat += num(double(x) + dx) + " " + num(st.mean) + " " + num(st.lo) + " " + num(st.hi) +
                 " " + std::to_string(x) + "\n";
        }
        const std::string idx = " index " + std::to_string(s);
        const std::string d = gp_str(fig.id + ".dat");
        const std::string title = series[s].empty() ? prose(metric) : series[s];
        plot += d + idx + " using 1:2 with linespoints lw 2 pt 7 ps 1 lc rgb '" + colour(s) +
                "' title " + gp_str(title) + ", \\\n     ";
        plot += d + idx + " using 1:2:3:4 with yerrorbars lw 1.5 pt 7 ps 0.6 lc rgb '" + colour(s) +
                "' notitle, \\\n     ";
      }
      plot.erase(plot.size() - 9);
      std::string settings = "set title " + gp_str(fig.title) + "\n";
      settings += categorical_xtics(tics);
      settings += "set xlabel " + gp_str(key) + "\n";
      settings += "set ylabel " + gp_str(axis_label(metric)) + "\n";
      settings +=
          "set grid ytics\nset key outside below center horizontal noenhanced width 2 height 1.5\n";
      fig.caption = capitalised(prose(metric)) + definition(metric) +
                    " at evaluation against the sweep's " + key +
                    " (its values in grid order): the mean of the per-seed means with the "
                    "Student-t 95% confidence interval over seeds as error bars" +
                    (series.size() > 1 ? ", one series per combination of the other grid keys"
                                       : std::string()) +
                    "; a point without an error bar has one seed.";
      MF_RETURN_IF_ERROR(fail(emit(options.gnuplot, dir, fig, dat,
                                   script(fig.id, fig.title, settings, "plot " + plot + "\n"))));
      out.push_back(std::move(fig));
    }
  }
  return out;
}

}  // namespace mf::report
