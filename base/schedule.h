// One scheduled value as a pure function of training progress (a schedule position: the
// schedule episode for curricula and learning rates, env steps for exploration rates). Used for
// learning rates, epsilon, temperatures, entropy coefficients and the curriculum, so a resumed
// or swapped run needs no schedule state.
//   constant:    v(x) = v0
//   linear:      v(x) = v0 + (v1 - v0) * min(1, x / span)
//   exponential: v(x) = v1 + (v0 - v1) * exp(-x / span)        (span = the time constant)
//   cosine:      v(x) = v1 + (v0 - v1) * (1 + cos(pi * min(1, x / span))) / 2
//   piecewise:   linear between points (x_k, v_k) sorted by x; v_0 before the first, the last
//                value after the last
// Negative positions count as 0. final_value() (the value for evaluation) is v1 for linear,
// exponential (its asymptote) and cosine, the last point's value for piecewise.
#pragma once

#include <concepts>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "base/status.h"

namespace mf {

enum class ScheduleKind : uint8_t { kConstant, kLinear, kExponential, kCosine, kPiecewise };

std::string_view to_string(ScheduleKind kind);
// Parses "constant", "linear", "exponential", "cosine" or "piecewise"; false for anything else.
bool parse_schedule_kind(std::string_view text, ScheduleKind* kind);

struct Schedule {
  ScheduleKind kind = ScheduleKind::kConstant;
  double start = 0.0;  // v0
  double end = 0.0;    // v1
  double span = 1.0;   // decay length (linear, cosine) or time constant (exponential), > 0
  std::vector<std::pair<double, double>> points;  // piecewise: (position, value), sorted

  static Schedule constant(double v);
  static Schedule linear(double v0, double v1, double span);
  static Schedule exponential(double v0, double v1, double time_constant);
  static Schedule cosine(double v0, double v1, double span);
  static Schedule piecewise(std::vector<std::pair<double, double>> points);

  double value_at(double position) const;
  // Any integer position (episode, step counter); a template so that value_at(5) is not
  // ambiguous between double and int64_t.
  template <std::integral Integer>
  double value_at(Integer position) const {
    return value_at(static_cast<double>(position));
  }
  double final_value() const;

  // Empty when usable, otherwise a message (without a field prefix).
  std::string check() const;
};

// A schedule from JSON, as plugins declare them in a parameter:
//   a number                                   constant
//   {"kind": "linear", "values": [v0, v1], "span": S}
//   {"kind": "exponential", "values": [v0, v1], "span": T}
//   {"kind": "cosine", "values": [v0, v1], "span": S}
//   {"kind": "piecewise", "points": [[x0, v0], [x1, v1], ...]}
// Errors name the JSON pointer under `pointer`.
Result<Schedule> schedule_from_json(const nlohmann::json& j, const std::string& pointer);
nlohmann::json schedule_to_json(const Schedule& s);

}  // namespace mf
