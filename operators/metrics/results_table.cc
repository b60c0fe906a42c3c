#include "operators/metrics/results_table.h"

#include <cmath>
#include <cstdio>
#include <string_view>

#include "operators/metrics/statistics.h"

namespace mf::metrics {
namespace {

std::string number(double v, int precision) {
  if (std::isnan(v)) return "—";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", precision, v);
  std::string s = buf;
  // "-0.000" reads as a sign error; print zero without a sign.
  bool zero = true;
  for (char c : s) {
    if (c != '-' && c != '0' && c != '.') zero = false;
  }
  if (zero && !s.empty() && s[0] == '-') s.erase(0, 1);
  return s;
}

std::vector<std::vector<double>> per_seed_values(const AlgorithmResult& r, Metric m) {
  std::vector<std::vector<double>> out;
  out.reserve(r.seeds.size());
  for (const std::vector<EpisodeMetrics>& eps : r.seeds) out.push_back(metric_values(eps, m));
  return out;
}

// Appends every part (plain appends avoid GCC 12's false -Wrestrict on "literal" + temporary).
template <typename... Parts>
void append(std::string& out, const Parts&... parts) {
  (out.append(std::string_view(parts)), ...);
}

}  // namespace

std::string format_results_table(const std::vector<AlgorithmResult>& results,
                                 const TableOptions& options) {
  const int p = options.precision;
  std::string out =
      "| algorithm | metric | mean ± std | episodes | seeds | mean of seed means | 95% CI of seed "
      "means |\n|---|---|---|---|---|---|---|\n";
  for (const AlgorithmResult& r : results) {
    for (Metric m : options.metrics) {
      const SeedSummary s = summarize_seeds(per_seed_values(r, m));
      append(out, "| ", r.name, " | ", metric_name(m), " | ", number(s.episodes.mean, p), " ± ",
             number(s.episodes.std, p), " | ", std::to_string(s.episodes.n), " | ",
             std::to_string(s.seed_means.size()), " | ", number(s.seeds.mean, p), " | ");
      if (std::isnan(s.ci_low)) {
        append(out, "—");
      } else {
        append(out, "[", number(s.ci_low, p), ", ", number(s.ci_high, p), "]");
      }
      append(out, " |\n");
    }
  }
  return out;
}

std::string format_metric_matrix(const std::vector<AlgorithmResult>& results,
                                 const TableOptions& options) {
  const int p = options.precision;
  std::string header = "| metric |";
  std::string rule = "|---|";
  for (const AlgorithmResult& r : results) {
    size_t episodes = 0;
    for (const auto& eps : r.seeds) episodes += eps.size();
    append(header, " ", r.name, " (n = ", std::to_string(episodes), ") |");
    append(rule, "---|");
  }
  std::string out;
  append(out, header, "\n", rule, "\n");
  for (Metric m : options.metrics) {
    append(out, "| ", metric_name(m), " |");
    for (const AlgorithmResult& r : results) {
      std::vector<double> pooled;
      for (const auto& eps : r.seeds) {
        for (const EpisodeMetrics& e : eps) pooled.push_back(metric_value(e, m));
      }
      const Summary s = summarize(pooled);
      append(out, " ", number(s.mean, p), " ± ", number(s.std, p), " |");
    }
    append(out, "\n");
  }
  return out;
}

}  // namespace mf::metrics
