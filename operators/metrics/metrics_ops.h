// Graph wrappers of the episode metrics (target mf_metrics_ops): the metrics.episode_log
// resource (an EpisodeReporter) and the metrics.accumulate operator, plus the summary table
// that `marlflow run` prints for every reporter.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "graph/registry.h"
#include "graph/report.h"
#include "graph/resource.h"
#include "operators/metrics/episode_metrics.h"

namespace mf {

class Runtime;

// Registers metrics.episode_log (resource) and metrics.accumulate.
Status register_metrics_operators(Registry& registry);

// Resource "metrics.episode_log": one row per finished single-env episode. Columns are fixed by
// the first metrics.accumulate that opens on it: "episode" (schedule episode), "env" (env row),
// then every metric of spec metrics.md in all_metrics() order, "env_steps", then the curriculum
// values in force and any extra (exploration coefficient) columns fed to the accumulator.
// Rows are appended in (episode, env) order. State dict: "rows" (doubles as i32 word pairs,
// [rows, columns, 2]) and strings "columns" (names joined by ',').
class EpisodeLogResource : public Resource, public EpisodeReporter {
 public:
  Status open(const ResourceContext& ctx) override;
  Status save_state(StateDict& out) const override;
  Status load_state(const StateDict& in) override;
  // mf.episode_reporter: tools find the log through interface_cast<EpisodeReporter>.
  const void* find_interface(std::string_view id) const override {
    return id == EpisodeReporter::kInterfaceId ? static_cast<const EpisodeReporter*>(this)
                                               : nullptr;
  }

  // Sets the columns (an error if already set to different ones).
  Status set_columns(const std::vector<std::string>& columns, int key_columns);
  // Appends a row of columns().size() values (allocates only past the reserved capacity).
  double* append_row();

  const std::vector<std::string>& columns() const override { return columns_; }
  int num_key_columns() const override { return key_columns_; }
  int64_t num_rows() const override { return rows_; }
  const double* row(int64_t i) const override {
    return data_.data() + static_cast<size_t>(i) * columns_.size();
  }
  void clear() override {
    rows_ = 0;
    data_.clear();
  }
  // Index of a column, -1 when absent.
  int column_index(const std::string& name) const;

 private:
  std::vector<std::string> columns_;
  int key_columns_ = 0;
  int64_t reserve_rows_ = 0;
  int64_t rows_ = 0;
  std::vector<double> data_;
};

// Markdown summary of a reporter: every value column as mean ± sample std over its rows, and n.
// When every metric of metrics.md is present, those rows come from mf::metrics'
// format_metric_matrix (title = the column header); the remaining value columns follow.
std::string format_reporter_summary(const EpisodeReporter& reporter, const std::string& title,
                                    int precision = 3);

// A summary table for every resource of `runtime` that is an EpisodeReporter with rows ("" when
// there is none); what `marlflow run` prints after the schedule.
std::string format_runtime_reports(const Runtime& runtime, int precision = 3);

// The rows of a reporter as EpisodeMetrics (missing metric columns stay 0).
std::vector<metrics::EpisodeMetrics> reporter_episodes(const EpisodeReporter& reporter);

}  // namespace mf
