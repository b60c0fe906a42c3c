// marlflow report RUN_DIR... [--out FILE]: the results table of spec/metrics.md ("Evaluation
// protocol") over finished run directories. Runs are grouped by pipeline name (one group per
// algorithm / setting); each run of a group is one seed. Per group and metric: mean ± sample std
// over all evaluation episodes of all seeds, the episode and seed counts and the Student-t 95%
// confidence interval of the per-seed means (operators/metrics/results_table.h).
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
      auto read = report::read_run(d, *tag);
      if (!read.ok()) fail(read.status().message());
      report::RunRecord& run = read.value();
      if (!tag->empty()) run.label += "@" + *tag;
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
