// EpisodeReporter: the tiny interface through which a resource exposes finished-episode rows to
// tools that do not know its type (`marlflow run` prints a summary table of every reporter
// resource; `marlflow train` writes metrics.csv from it). Header only.
//
// A reporter is a table of doubles: columns() names every column, the first num_key_columns()
// identify a row (e.g. "episode", "env") and the rest are values (metrics, curriculum values,
// exploration coefficients). Rows are appended in a fixed order that does not depend on the
// thread count. Tools find reporters with interface_cast<EpisodeReporter>(resource)
// (graph/resource.h); a reporter resource answers find_interface(EpisodeReporter::kInterfaceId).
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <vector>

namespace mf {

class EpisodeReporter {
 public:
  static constexpr std::string_view kInterfaceId = "mf.episode_reporter";
  virtual ~EpisodeReporter() = default;
  // Every column name, keys first. Fixed once the graphs are open.
  virtual const std::vector<std::string>& columns() const = 0;
  // How many leading columns are keys rather than values.
  virtual int num_key_columns() const = 0;
  virtual int64_t num_rows() const = 0;
  // Row i (0 <= i < num_rows()): columns().size() values, valid until the next append or clear.
  virtual const double* row(int64_t i) const = 0;
  // Drops every row (columns stay).
  virtual void clear() = 0;
};

// CounterSource: a resource that counts work done (`marlflow train` sums them into its
// counters). add_counters adds this resource's totals to `out` under fixed names:
// "env_steps" (one env step = every agent of one env acts once), "agent_steps" and
// "gradient_steps" (optimiser steps). Totals belong to the resource's state, so a resumed run
// continues them. Tools find sources with interface_cast<CounterSource>(resource); a source
// answers find_interface(CounterSource::kInterfaceId) and lists the id in its contract's
// `provides`.
class CounterSource {
 public:
  static constexpr std::string_view kInterfaceId = "mf.counter_source";
  virtual ~CounterSource() = default;
  virtual void add_counters(std::map<std::string, int64_t>& out) const = 0;
};

}  // namespace mf
