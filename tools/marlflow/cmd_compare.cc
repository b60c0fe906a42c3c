// marlflow compare EXPERIMENT.json [--seeds K] [--jobs J] [--out DIR]: the runs an experiment
// names (tools/report/experiment.h), trained where missing, reused where finished, resumed where
// interrupted, then results.{md,csv,json}, the marl-eval export, figures and report.html
// (tools/marlflow/experiment_runner.h).
#include <iostream>

#include "tools/marlflow/commands.h"
#include "tools/marlflow/experiment_runner.h"

namespace mf::cli {

void add_compare_command(CLI::App& app) {
  auto file = std::make_shared<std::string>();
  auto seeds = std::make_shared<int>(0);
  auto options = std::make_shared<ExperimentOptions>();
  auto validate_only = std::make_shared<bool>(false);
  CLI::App* cmd = app.add_subcommand(
      "compare",
      "run an experiment (pipelines x seeds x overrides): train what is missing, reuse or resume "
      "the rest, write results, figures and report.html");
  cmd->add_option("experiment", *file, "experiment JSON file (e.g. experiments/report.json)")
      ->required();
  cmd->add_option("--seeds", *seeds, "seeds 1..K for every run (references keep theirs)")
      ->check(CLI::Range(1, 1000));
  add_experiment_run_options(cmd, options.get());
  cmd->add_option("--out", options->out, "the experiment's folder (default runs/<name>)");
  cmd->add_option("--precision", options->precision, "digits after the decimal point")
      ->check(CLI::Range(0, 12));
  cmd->add_flag(
      "--no-figures", [options](int64_t) { options->figures = false; }, "no gnuplot figures");
  cmd->add_flag(
      "--no-html", [options](int64_t) { options->html = false; }, "no report.html");
  cmd->add_flag("--quiet", options->quiet, "list only the runs that need work");
  cmd->add_flag("--validate", *validate_only,
                "check the experiment and its pipelines; run nothing");
  cmd->callback([file, seeds, options, validate_only] {
    Diagnostics problems;
    report::Experiment ex = report::load_experiment(*file, *seeds, &problems);
    if (!problems.empty()) {
      std::cerr << format_diagnostics(problems) << problems.size() << " problem"
                << (problems.size() == 1 ? "" : "s") << " in " << *file << "\n";
      throw Exit{1};
    }
    ExperimentOptions o = *options;
    if (o.out.empty()) o.out = "runs/" + ex.name;
    if (*validate_only) {
      for (const auto& run : ex.runs) {
        PipelineArgs pa;
        pa.file = run.pipeline;
        pa.sets = run.sets;
        if (!load_pipeline(pa).ok()) {
          std::cerr << *file << ":" << run.pointer << ": label '" << run.label
                    << "': the pipeline does not load with these overrides (above)\n";
          throw Exit{1};
        }
      }
      std::cout << "ok: " << *file << " (" << ex.runs.size() << " labels)\n";
      return;
    }
    run_experiment(ex, o);
  });
}

}  // namespace mf::cli
