// What `marlflow compare` and `marlflow sweep` share: an experiment's runs are planned (reuse a
// finished run matched by pipeline hash, --set overrides and seed; resume an interrupted one;
// retrain a stale one), trained J side by side as child processes of this binary (each pinned
// to its own cores), recorded for replays, then read back into results.{csv,json,md}, the
// marl-eval export, the figures and report.html.
//
// Under `mpirun -np R`, every rank plans, rank 0 checks that all planned alike (the same
// experiment and --out folder, on a file system they share), and the runs that need work are
// dealt round-robin: rank r takes the r-th, (r+R)-th, ... Each rank runs its share J side by side
// on its own cores; rank 0 reports progress and writes the results, which are those of a
// serial run since each training's numbers depend only on its pipeline and seed.
#pragma once

#include <CLI/CLI.hpp>
#include <string>
#include <vector>

#include "tools/report/experiment.h"
#include "tools/report/results.h"

namespace mf::cli {

struct ExperimentOptions {
  std::string out;  // the experiment's folder (runs/, logs/, figures/, results.*, report.html)
  int jobs = 1;     // trainings side by side
  bool quiet = false;
  int precision = 3;
  bool figures = true;  // gnuplot figures (and their inlining in report.html)
  bool html = true;     // report.html
  report::StatsOptions stats;
  // marlflow sweep: the metrics of the sensitivity figures (empty: none).
  std::vector<std::string> sensitivity_metrics;
  // Under mpirun: how long a rank may go without a word from a rank it waits on (each sends a
  // heartbeat every second) before it ends the job, naming the silent one.
  double rank_timeout_s = 60.0;
};

// --jobs, and --rank-timeout for runs spread over the ranks of an mpirun job.
void add_experiment_run_options(CLI::App* cmd, ExperimentOptions* options);

// Runs `ex` into options.out; prints the plan, progress, the results table and the paths it
// wrote. Throws Exit{1} (after every job has ended) when any run fails, naming its log.
void run_experiment(const report::Experiment& ex, const ExperimentOptions& options);

}  // namespace mf::cli
