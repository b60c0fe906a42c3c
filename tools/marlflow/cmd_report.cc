// marlflow report RUN_DIR... [--out FILE]: the results table of spec/metrics.md ("Evaluation
// protocol") over finished run directories. Runs are grouped by pipeline name (one group per
// algorithm / setting); each run of a group is one seed. Per group and metric: mean ± sample std
// over all evaluation episodes of all seeds, the episode and seed counts and the Student-t 95%
// confidence interval of the per-seed means (operators/metrics/results_table.h). The runs of one
// group must share one setting (report::RunRecord::setting: the trained pipeline, overrides
// included, seed aside): runs of one pipeline trained with other --set values are refused unless
// --label puts them in groups of their own (or pools them on purpose). --by-spacing adds the
// table again with each group's episodes split by how close the episode's landmarks are (from
// the replay of every evaluation episode, report::landmark_spacing).
#include <algorithm>
#include <cstdio>
#include <iostream>
#include <map>
#include <set>

#include "operators/metrics/results_table.h"
#include "tools/marlflow/commands.h"
#include "tools/report/run_results.h"
#include "tools/train/checkpoint.h"
#include "tools/train/run_dir.h"

namespace mf::cli {
namespace {

[[noreturn]] void fail(const std::string& message) {
  std::cerr << "error: " << message << "\n";
  throw Exit{1};
}

std::string number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

// "spacing<0.3", "0.3<=spacing<0.6", ..., "spacing>=0.6": bin b of the edges.
std::string spacing_bin_name(const std::vector<double>& edges, size_t b) {
  if (b == 0) return "spacing<" + number(edges.front());
  if (b == edges.size()) return "spacing>=" + number(edges.back());
  return number(edges[b - 1]) + "<=spacing<" + number(edges[b]);
}

// Each group's episodes split by landmark spacing: one group per (group, bin) with episodes,
// seeds without an episode in the bin left out of it.
std::vector<metrics::AlgorithmResult> split_by_spacing(
    const std::vector<metrics::AlgorithmResult>& results,
    const std::vector<std::vector<std::vector<double>>>& spacing,
    const std::vector<double>& edges) {
  std::vector<metrics::AlgorithmResult> out;
  for (size_t g = 0; g < results.size(); ++g)
    for (size_t b = 0; b <= edges.size(); ++b) {
      metrics::AlgorithmResult r{results[g].name + " " + spacing_bin_name(edges, b), {}};
      for (size_t s = 0; s < results[g].seeds.size(); ++s) {
        std::vector<metrics::EpisodeMetrics> in_bin;
        for (size_t k = 0; k < results[g].seeds[s].size(); ++k) {
          const double d = spacing[g][s][k];
          const size_t bin =
              static_cast<size_t>(std::upper_bound(edges.begin(), edges.end(), d) - edges.begin());
          if (bin == b) in_bin.push_back(results[g].seeds[s][k]);
        }
        if (!in_bin.empty()) r.seeds.push_back(std::move(in_bin));
      }
      if (!r.seeds.empty()) out.push_back(std::move(r));
    }
  return out;
}

}  // namespace

void add_report_command(CLI::App& app) {
  auto dirs = std::make_shared<std::vector<std::string>>();
  auto out = std::make_shared<std::string>();
  auto precision = std::make_shared<int>(3);
  auto tag = std::make_shared<std::string>();
  auto labels = std::make_shared<std::vector<std::string>>();
  auto edges = std::make_shared<std::vector<double>>();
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
  cmd->add_option("--label", *labels,
                  "LABEL=RUN_DIR: report that run (one of the run directories) in the group "
                  "LABEL instead of its pipeline name's; runs that all carry one --label are "
                  "pooled even when their settings differ (repeatable)");
  cmd->add_option("--by-spacing", *edges,
                  "EDGE,...: the table again with each group's episodes split at these "
                  "distances between an episode's two closest landmarks (e.g. 0.3,0.6: two "
                  "agents on landmarks closer than 0.3 overlap); needs the replay of every "
                  "evaluation episode (marlflow eval DIR --record 100 [--tag TAG])")
      ->delimiter(',');
  cmd->callback([dirs, out, precision, tag, labels, edges] {
    for (size_t i = 0; i < edges->size(); ++i)
      if (!((*edges)[i] > 0.0) || (i > 0 && !((*edges)[i] > (*edges)[i - 1])))
        fail("--by-spacing: expected increasing positive distances, got '" + number((*edges)[i]) +
             "' at position " + std::to_string(i + 1));
    if (!tag->empty())
      if (std::string e = train::RunDirectory::check_tag(*tag); !e.empty())
        fail("--tag '" + *tag + "': " + e);
    std::map<std::string, std::string> label_of;  // run directory (as given) -> --label
    for (const std::string& l : *labels) {
      const size_t eq = l.find('=');
      if (eq == std::string::npos || eq == 0 || eq + 1 == l.size())
        fail("--label '" + l + "': expected LABEL=RUN_DIR");
      const std::string dir = l.substr(eq + 1);
      if (std::find(dirs->begin(), dirs->end(), dir) == dirs->end())
        fail("--label '" + l + "': " + dir + " is not one of the run directories given");
      if (!label_of.emplace(dir, l.substr(0, eq)).second)
        fail("--label '" + l + "': " + dir + " is labelled twice");
    }
    std::vector<metrics::AlgorithmResult> results;  // in order of first appearance
    std::map<std::string, size_t> index;
    std::map<std::string, std::set<uint64_t>> seeds;
    struct First {  // the first run of a group: what the others must match
      std::string dir;
      nlohmann::ordered_json setting;
      std::string hash;
      bool labelled = false;
    };
    std::map<std::string, First> first;
    std::vector<std::vector<std::vector<double>>> spacing;  // [group][seed][episode]
    for (const std::string& d : *dirs) {
      auto read = report::read_run(d, *tag);
      if (!read.ok()) fail(read.status().message());
      report::RunRecord& run = read.value();
      const auto labelled = label_of.find(d);
      if (labelled != label_of.end())
        run.label = labelled->second;
      else if (!tag->empty())
        run.label += "@" + *tag;
      const bool explicit_label = labelled != label_of.end();
      auto [f, is_first] =
          first.emplace(run.label, First{d, run.setting, run.setting_hash, explicit_label});
      if (!is_first) {
        f->second.labelled = f->second.labelled && explicit_label;
        if (!f->second.labelled && run.setting_hash != f->second.hash) {
          const nlohmann::ordered_json diff =
              nlohmann::ordered_json::diff(f->second.setting, run.setting);
          const std::string where =
              diff.empty() ? std::string("?") : diff[0].value("path", std::string("?"));
          fail(d + ": its setting (pipeline, --set overrides, --swap-at" +
               (tag->empty() ? std::string() : ", eval --set") + "; seed aside; hash " +
               run.setting_hash + ") differs from that of " + f->second.dir + " (hash " +
               f->second.hash + ") at " + where + ": runs of different settings are not " +
               "pooled as seeds of '" + run.label + "'; give them different labels with " +
               "--label LABEL=RUN_DIR, or label every run of the group to pool them anyway");
        }
      }
      if (!seeds[run.label].insert(run.seed).second)
        fail(d + ": a second run of pipeline '" + run.label + "' with seed " +
             std::to_string(run.seed) + " (each run of a group must be another seed)");
      auto [it, added] = index.emplace(run.label, results.size());
      if (added) {
        results.push_back(metrics::AlgorithmResult{run.label, {}});
        spacing.emplace_back();
      }
      if (!edges->empty()) {
        auto s = report::landmark_spacing(d, *tag, run.eval.size());
        if (!s.ok()) fail("--by-spacing: " + s.status().message());
        spacing[it->second].push_back(std::move(s.value()));
      }
      results[it->second].seeds.push_back(std::move(run.eval));
    }
    metrics::TableOptions options;
    options.precision = *precision;
    std::string text =
        "## Evaluation results\n\n" + metrics::format_results_table(results, options) +
        "\n## All episodes of all seeds\n\n" + metrics::format_metric_matrix(results, options);
    if (!edges->empty())
      text +=
          "\n## By landmark spacing\n\nspacing: the distance between the episode's two "
          "closest landmarks; a group's seeds without an episode in a bin are left out of "
          "that row.\n\n" +
          metrics::format_results_table(split_by_spacing(results, spacing, *edges), options);
    std::cout << text;
    if (!out->empty()) {
      Status st = train::write_file_atomic(*out, text);
      if (!st.ok()) fail(*out + ": " + st.message());
    }
  });
}

}  // namespace mf::cli
