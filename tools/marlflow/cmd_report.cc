// marlflow report RUN_DIR... [--out FILE]: the results table of spec/metrics.md ("Evaluation
// protocol") over finished run directories. Runs are grouped by pipeline name (one group per
// algorithm / setting); each run of a group is one seed. Per group and metric: mean ± sample std
// over all evaluation episodes of all seeds, the episode and seed counts and the Student-t 95%
// confidence interval of the per-seed means (operators/metrics/results_table.h). The runs of one
// group must share one setting (report::RunRecord::setting: the trained pipeline, overrides
// included, seed aside): runs of one pipeline trained with other --set values are refused unless
// --label puts them in groups of their own (or pools them on purpose).
#include <algorithm>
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

}  // namespace

void add_report_command(CLI::App& app) {
  auto dirs = std::make_shared<std::vector<std::string>>();
  auto out = std::make_shared<std::string>();
  auto precision = std::make_shared<int>(3);
  auto tag = std::make_shared<std::string>();
  auto labels = std::make_shared<std::vector<std::string>>();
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
  cmd->callback([dirs, out, precision, tag, labels] {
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
      if (added) results.push_back(metrics::AlgorithmResult{run.label, {}});
      results[it->second].seeds.push_back(std::move(run.eval));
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
