#include "tools/report/results.h"

#include <cmath>
#include <cstdio>
#include <map>

#include "operators/metrics/statistics.h"

namespace mf::report {
namespace {

using nlohmann::ordered_json;

ordered_json number_or_null(double v) {
  return std::isfinite(v) ? ordered_json(v) : ordered_json(nullptr);
}

// The statistics object of one metric from its values per seed.
ordered_json metric_stats(const std::vector<std::vector<double>>& per_seed,
                          const StatsOptions& options) {
  const metrics::SeedSummary s = metrics::summarize_seeds(per_seed, options.confidence);
  std::vector<double> pooled;
  for (const auto& seed : per_seed) pooled.insert(pooled.end(), seed.begin(), seed.end());
  const metrics::Interval iqm_ci = metrics::iqm_bootstrap_ci(
      per_seed, options.bootstrap_samples, options.bootstrap_seed, options.confidence);
  ordered_json o;
  o["mean"] = number_or_null(s.episodes.mean);
  o["std"] = number_or_null(s.episodes.std);
  o["n"] = s.episodes.n;
  o["seeds"] = per_seed.size();
  o["seed_mean"] = number_or_null(s.seeds.mean);
  o["seed_std"] = number_or_null(s.seeds.std);
  o["ci95_low"] = number_or_null(s.ci_low);
  o["ci95_high"] = number_or_null(s.ci_high);
  o["iqm"] = number_or_null(metrics::interquartile_mean(pooled));
  o["iqm_ci95_low"] = number_or_null(iqm_ci.low);
  o["iqm_ci95_high"] = number_or_null(iqm_ci.high);
  return o;
}

double summary_number(const RunRecord& run, const std::string& key) {
  const auto it = run.summary.find(key);
  return it != run.summary.end() && it->is_number() ? it->get<double>() : std::nan("");
}

std::string fixed(const ordered_json& v, int precision) {
  if (!v.is_number()) return "—";
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", precision, v.get<double>());
  std::string s = b;
  if (s.rfind("-", 0) == 0) s = "−" + s.substr(1);  // a real minus sign
  return s;
}

// Precision per column: counts and seconds need fewer digits than fractions.
int digits_of(const std::string& metric, int precision) {
  if (metric == "env_steps" || metric == "env_steps_per_s") return 0;
  if (metric == "train_s") return 1;
  return precision;
}

std::string g17(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

}  // namespace

const std::vector<std::string>& run_figure_names() {
  static const std::vector<std::string> names = {"env_steps", "train_s", "env_steps_per_s"};
  return names;
}

ordered_json results_json(const std::string& experiment, const std::vector<LabelRuns>& labels,
                          const StatsOptions& options, const std::vector<ordered_json>& grids) {
  ordered_json out;
  out["format"] = "marlflow-results";
  out["version"] = 1;
  out["experiment"] = experiment;
  out["bootstrap"] = {{"samples", options.bootstrap_samples},
                      {"seed", options.bootstrap_seed},
                      {"confidence", options.confidence}};
  out["labels"] = ordered_json::array();
  for (size_t l = 0; l < labels.size(); ++l) {
    const LabelRuns& label = labels[l];
    ordered_json row;
    row["label"] = label.label;
    row["pipeline"] = label.pipeline;
    row["reference"] = label.reference;
    row["seeds"] = ordered_json::array();
    row["runs"] = ordered_json::array();
    for (const RunRecord& run : label.runs) {
      row["seeds"].push_back(run.seed);
      row["runs"].push_back(run.dir);
    }
    if (l < grids.size() && !grids[l].is_null()) row["grid"] = grids[l];
    ordered_json& m = row["metrics"];
    for (metrics::Metric metric : metrics::all_metrics()) {
      std::vector<std::vector<double>> per_seed;
      for (const RunRecord& run : label.runs)
        per_seed.push_back(metrics::metric_values(run.eval, metric));
      m[std::string(metrics::metric_name(metric))] = metric_stats(per_seed, options);
    }
    for (const std::string& name : run_figure_names()) {
      std::vector<std::vector<double>> per_seed;
      for (const RunRecord& run : label.runs) per_seed.push_back({summary_number(run, name)});
      m[name] = metric_stats(per_seed, options);
    }
    out["labels"].push_back(std::move(row));
  }
  return out;
}

std::string results_csv(const ordered_json& results) {
  static const char* fields[] = {"mean",         "std",      "n",         "seeds", "seed_mean",
                                 "seed_std",     "ci95_low", "ci95_high", "iqm",   "iqm_ci95_low",
                                 "iqm_ci95_high"};
  std::string out = "label,pipeline,reference,metric";
  for (const char* f : fields) out += std::string(",") + f;
  out += "\n";
  for (const auto& row : results.at("labels")) {
    for (const auto& [metric, stats] : row.at("metrics").items()) {
      out += row.at("label").get<std::string>() + "," + row.at("pipeline").get<std::string>() +
             "," + (row.at("reference").get<bool>() ? "true" : "false") + "," + metric;
      for (const char* f : fields) {
        const ordered_json& v = stats.at(f);
        out += ",";
        if (v.is_number_integer() || v.is_number_unsigned())
          out += std::to_string(v.get<int64_t>());
        else if (v.is_number())
          out += g17(v.get<double>());
      }
      out += "\n";
    }
  }
  return out;
}

std::string results_markdown(const ordered_json& results, int precision) {
  struct Column {
    const char* metric;
    const char* title;
  };
  static const Column columns[] = {
      {"shaped_return", "shaped return"},
      {"min_landmark_distance", "min landmark distance"},
      {"landmarks_covered", "landmarks covered"},
      {"raw_return", "raw return (per agent)"},
      {"landmarks_covered_tau", "covered (τ = 0.15)"},
      {"collision_rate", "collision rate"},
      {"env_steps", "env steps"},
      {"train_s", "training s"},
      {"env_steps_per_s", "env-steps/s"},
  };
  std::string out = "| label | seeds |";
  std::string rule = "|---|---:|";
  for (const Column& c : columns) {
    out += std::string(" ") + c.title + " |";
    rule += "---:|";
  }
  out += "\n" + rule + "\n";
  for (const auto& row : results.at("labels")) {
    const ordered_json& m = row.at("metrics");
    out += "| " + row.at("label").get<std::string>() +
           (row.at("reference").get<bool>() ? " (reference)" : "") + " | " +
           std::to_string(row.at("seeds").size()) + " |";
    for (const Column& c : columns) {
      const ordered_json& s = m.at(c.metric);
      const int d = digits_of(c.metric, precision);
      out += " " + fixed(s.at("mean"), d) + " ± " + fixed(s.at("std"), d) + " |";
    }
    out += "\n";
  }
  out +=
      "\nmean ± sample std over all evaluation episodes of all seeds (env steps, training "
      "seconds and env-steps/s: over seeds).\n\n";
  out +=
      "| label | metric | seeds | mean of seed means | 95% CI (t, seed means) | IQM (episodes) | "
      "IQM 95% CI (bootstrap) |\n|---|---|---:|---:|---|---:|---|\n";
  for (const auto& row : results.at("labels")) {
    for (const Column& c : columns) {
      const std::string metric = c.metric;
      if (metric == "env_steps" || metric == "train_s" || metric == "env_steps_per_s") continue;
      const ordered_json& s = row.at("metrics").at(metric);
      const int d = digits_of(metric, precision);
      out += "| " + row.at("label").get<std::string>() + " | " + metric + " | " +
             std::to_string(s.at("seeds").get<int64_t>()) + " | " + fixed(s.at("seed_mean"), d) +
             " | [" + fixed(s.at("ci95_low"), d) + ", " + fixed(s.at("ci95_high"), d) + "] | " +
             fixed(s.at("iqm"), d) + " | [" + fixed(s.at("iqm_ci95_low"), d) + ", " +
             fixed(s.at("iqm_ci95_high"), d) + "] |\n";
    }
  }
  const ordered_json& b = results.at("bootstrap");
  out +=
      "\nCI (t): Student-t 95% interval of the per-seed means (— with one seed). IQM: mean of "
      "the middle half of all evaluation episodes of all seeds; its CI: percentile bootstrap "
      "(" +
      std::to_string(b.at("samples").get<int>()) +
      " replicates) resampling seeds, then each drawn seed's episodes.\n";
  return out;
}

ordered_json marl_eval_json(const std::vector<LabelRuns>& labels) {
  ordered_json out = ordered_json::object();
  for (const LabelRuns& label : labels) {
    if (label.reference) continue;
    for (const RunRecord& run : label.runs) {
      // The task: simple_spread_v3, with the team size and episode length when they are not
      // PettingZoo's defaults (3 agents, 25 steps).
      std::string task = "simple_spread_v3";
      const ordered_json params =
          run.pipeline.value("/resources/env/params"_json_pointer, ordered_json::object());
      const int agents = params.value("agents", 3);
      const int cycles = params.value("max_cycles", 25);
      if (agents != 3) task += "_n" + std::to_string(agents);
      if (cycles != 25) task += "_t" + std::to_string(cycles);
      ordered_json step;
      step["step_count"] = static_cast<int64_t>(summary_number(run, "env_steps"));
      ordered_json absolute = ordered_json::object();
      // marl-eval's tools default to the metric "return": PettingZoo's per-agent raw return.
      std::vector<double> ret = metrics::metric_values(run.eval, metrics::Metric::kRawReturn);
      step["return"] = ret;
      absolute["return"] = ret;
      for (metrics::Metric metric : metrics::all_metrics()) {
        const std::vector<double> v = metrics::metric_values(run.eval, metric);
        step[std::string(metrics::metric_name(metric))] = v;
        absolute[std::string(metrics::metric_name(metric))] = v;
      }
      ordered_json& r = out["MPE"][task][label.label]["run_" + std::to_string(run.seed)];
      r["step_0"] = std::move(step);
      r["absolute_metrics"] = std::move(absolute);
    }
  }
  return out;
}

}  // namespace mf::report
