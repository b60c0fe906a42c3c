// marlflow sweep PIPELINE --grid KEY=V1,V2 [--grid ...] [--seeds K] [--jobs J] [--out DIR]
// [--set ...]: a grid over pipeline values (the report tuned the learning rate and the Gumbel
// temperature this way) run as an experiment — one label per grid point — with the results,
// figures and report of `marlflow compare`, plus a sensitivity figure per key and metric.
#include <filesystem>
#include <iostream>
#include <set>

#include "tools/marlflow/commands.h"
#include "tools/marlflow/experiment_runner.h"
#include "tools/train/run_dir.h"

namespace mf::cli {
namespace {

[[noreturn]] void fail(const std::string& message) {
  std::cerr << "error: " << message << "\n";
  throw Exit{1};
}

struct Axis {
  std::string key;                  // dotted path, as --set
  std::string name;                 // its part of a label
  std::vector<std::string> values;  // as written
};

// "resources.actor.params.lr=3e-4,1e-3" -> an axis; errors name the option.
Axis parse_axis(const std::string& text) {
  const size_t eq = text.find('=');
  if (eq == 0 || eq == std::string::npos || eq + 1 == text.size())
    fail("--grid '" + text + "': expected KEY=V1,V2,... (a dotted pipeline path, as --set)");
  Axis a;
  a.key = text.substr(0, eq);
  size_t start = eq + 1;
  for (;;) {
    const size_t comma = text.find(',', start);
    const std::string v = text.substr(start, comma - start);
    if (v.empty()) fail("--grid '" + text + "': an empty value");
    a.values.push_back(v);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  std::set<std::string> seen(a.values.begin(), a.values.end());
  if (seen.size() != a.values.size()) fail("--grid '" + text + "': a value is listed twice");
  return a;
}

// A label-safe form of `s`: characters outside [A-Za-z0-9_.-] become '-'.
std::string label_safe(const std::string& s) {
  std::string out = s;
  for (char& c : out)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '_' && c != '.' && c != '-') c = '-';
  return out;
}

nlohmann::ordered_json value_of(const std::string& text) {
  try {
    return nlohmann::ordered_json::parse(text);
  } catch (const std::exception&) {
    return text;  // as --set: JSON, else a string
  }
}

}  // namespace

void add_sweep_command(CLI::App& app) {
  auto file = std::make_shared<std::string>();
  auto grid = std::make_shared<std::vector<std::string>>();
  auto sets = std::make_shared<std::vector<std::string>>();
  auto seeds = std::make_shared<int>(3);
  auto name = std::make_shared<std::string>();
  auto options = std::make_shared<ExperimentOptions>();
  CLI::App* cmd = app.add_subcommand(
      "sweep",
      "a grid over pipeline values x seeds, run as an experiment: results, figures, report.html "
      "and a sensitivity figure per key");
  cmd->add_option("pipeline", *file, "pipeline JSON file")->required();
  cmd->add_option("--grid", *grid,
                  "KEY=V1,V2,...: a dotted pipeline path and its values; "
                  "repeatable (the grid is their product)")
      ->required();
  cmd->add_option("--set", *sets, "a fixed override for every grid point (as train --set)");
  cmd->add_option("--seeds", *seeds, "seeds 1..K per grid point (default 3)")
      ->check(CLI::Range(1, 1000));
  add_experiment_run_options(cmd, options.get());
  cmd->add_option("--name", *name, "the sweep's name (default sweep-<pipeline file stem>)");
  cmd->add_option("--out", options->out, "the sweep's folder (default runs/<name>)");
  cmd->add_flag(
      "--no-figures", [options](int64_t) { options->figures = false; }, "no gnuplot figures");
  cmd->add_flag(
      "--no-html", [options](int64_t) { options->html = false; }, "no report.html");
  cmd->add_flag("--quiet", options->quiet, "list only the runs that need work");
  cmd->callback([file, grid, sets, seeds, name, options] {
    std::vector<Axis> axes;
    std::set<std::string> keys;
    for (const std::string& g : *grid) {
      axes.push_back(parse_axis(g));
      if (!keys.insert(axes.back().key).second)
        fail("--grid: key '" + axes.back().key + "' is given twice");
    }
    // Each axis is named by its key's last part ("lr"), or where two keys share it by the key
    // without "resources." and ".params." ("actor.lr", "critic.lr").
    auto last_part = [](const std::string& key) {
      const size_t dot = key.rfind('.');
      return dot == std::string::npos ? key : key.substr(dot + 1);
    };
    auto compact = [](std::string key) {
      if (key.rfind("resources.", 0) == 0) key = key.substr(10);
      for (size_t at; (at = key.find(".params.")) != std::string::npos;) key.replace(at, 8, ".");
      return key;
    };
    for (Axis& a : axes) {
      a.name = last_part(a.key);
      int same = 0;
      for (const Axis& b : axes) same += last_part(b.key) == a.name;
      if (same > 1) a.name = compact(a.key);
    }
    size_t points = 1;
    for (const Axis& a : axes) {
      points *= a.values.size();
      if (points > 10000) fail("--grid: more than 10000 grid points");
    }
    report::Experiment ex;
    ex.name = name->empty() ? "sweep-" + std::filesystem::path(*file).stem().string() : *name;
    if (std::string e = train::RunDirectory::check_tag(ex.name); !e.empty())
      fail("--name '" + ex.name + "': " + e);
    ex.file = "<sweep>";
    std::string grid_text;
    for (const std::string& g : *grid) grid_text += (grid_text.empty() ? "" : " ") + g;
    ex.description = "sweep of " + *file + " over " + grid_text;
    for (size_t p = 0; p < points; ++p) {
      report::ExperimentRun run;
      run.pipeline = *file;
      run.sets = *sets;
      run.pointer = "/grid/" + std::to_string(p);
      run.grid = nlohmann::ordered_json::object();
      size_t rest = p;
      std::vector<size_t> index(axes.size());
      for (size_t k = axes.size(); k-- > 0;) {  // the last key varies fastest
        index[k] = rest % axes[k].values.size();
        rest /= axes[k].values.size();
      }
      for (size_t k = 0; k < axes.size(); ++k) {
        const std::string& v = axes[k].values[index[k]];
        run.sets.push_back(axes[k].key + "=" + v);
        run.grid[axes[k].key] = value_of(v);
        run.label += (k == 0 ? "" : "_") + label_safe(axes[k].name + "-" + v);
      }
      if (run.label.size() > 64) run.label = "point-" + std::to_string(p);
      for (int s = 1; s <= *seeds; ++s) run.seeds.push_back(static_cast<uint64_t>(s));
      ex.runs.push_back(std::move(run));
    }
    std::set<std::string> labels;
    for (const auto& r : ex.runs)
      if (!labels.insert(r.label).second)
        fail("--grid: two grid points get the label '" + r.label +
             "' (values that differ only in characters outside [A-Za-z0-9_.-])");
    ExperimentOptions o = *options;
    if (o.out.empty()) o.out = "runs/" + ex.name;
    o.sensitivity_metrics = {"raw_return", "landmarks_covered_tau", "collision_rate"};
    run_experiment(ex, o);
  });
}

}  // namespace mf::cli
