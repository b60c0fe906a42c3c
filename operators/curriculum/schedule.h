// One scheduled value over training episodes (../shared/spec/metrics.md, "Curriculum").
//   linear:      v(e) = v0 + (v1 - v0) * min(1, e / E_decay)
//   exponential: v(e) = v1 + (v0 - v1) * exp(-e / T)
//   constant:    v(e) = v0 (= v1)
// The final value, used for evaluation, is v1 for every kind (the exponential's asymptote).
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

namespace mf::curriculum {

enum class ScheduleKind { kLinear, kExponential, kConstant };

std::string_view to_string(ScheduleKind kind);
// Parses "linear", "exponential" or "constant"; returns false for anything else.
bool parse_schedule_kind(std::string_view text, ScheduleKind* kind);

struct Schedule {
  ScheduleKind kind = ScheduleKind::kConstant;
  double start = 0.0;           // v0
  double end = 0.0;             // v1
  double decay_episodes = 1.0;  // E_decay (linear), > 0
  double time_constant = 1.0;   // T (exponential), > 0

  static Schedule linear(double v0, double v1, double decay_episodes);
  static Schedule exponential(double v0, double v1, double time_constant);
  static Schedule constant(double v);

  // Value at training episode `episode` (0-based; negative episodes are treated as 0).
  double value_at(int64_t episode) const;
  double final_value() const { return end; }

  // Empty when the parameters are usable, otherwise a message (without a field prefix).
  std::string check() const;
};

}  // namespace mf::curriculum
