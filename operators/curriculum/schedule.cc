#include "operators/curriculum/schedule.h"

#include <algorithm>
#include <cmath>

namespace mf::curriculum {

std::string_view to_string(ScheduleKind kind) {
  switch (kind) {
    case ScheduleKind::kLinear:
      return "linear";
    case ScheduleKind::kExponential:
      return "exponential";
    case ScheduleKind::kConstant:
      return "constant";
  }
  return "unknown";
}

bool parse_schedule_kind(std::string_view text, ScheduleKind* kind) {
  if (text == "linear") {
    *kind = ScheduleKind::kLinear;
  } else if (text == "exponential") {
    *kind = ScheduleKind::kExponential;
  } else if (text == "constant") {
    *kind = ScheduleKind::kConstant;
  } else {
    return false;
  }
  return true;
}

Schedule Schedule::linear(double v0, double v1, double decay_episodes) {
  Schedule s;
  s.kind = ScheduleKind::kLinear;
  s.start = v0;
  s.end = v1;
  s.decay_episodes = decay_episodes;
  return s;
}

Schedule Schedule::exponential(double v0, double v1, double time_constant) {
  Schedule s;
  s.kind = ScheduleKind::kExponential;
  s.start = v0;
  s.end = v1;
  s.time_constant = time_constant;
  return s;
}

Schedule Schedule::constant(double v) {
  Schedule s;
  s.kind = ScheduleKind::kConstant;
  s.start = v;
  s.end = v;
  return s;
}

double Schedule::value_at(int64_t episode) const {
  const double e = static_cast<double>(std::max<int64_t>(episode, 0));
  switch (kind) {
    case ScheduleKind::kLinear:
      return start + (end - start) * std::min(1.0, e / decay_episodes);
    case ScheduleKind::kExponential:
      return end + (start - end) * std::exp(-e / time_constant);
    case ScheduleKind::kConstant:
      return start;
  }
  return start;
}

std::string Schedule::check() const {
  if (!std::isfinite(start) || !std::isfinite(end)) return "start and end values must be finite";
  if (kind == ScheduleKind::kLinear && !(decay_episodes > 0.0 && std::isfinite(decay_episodes))) {
    return "decay_episodes must be a positive number";
  }
  if (kind == ScheduleKind::kExponential &&
      !(time_constant > 0.0 && std::isfinite(time_constant))) {
    return "time_constant must be a positive number";
  }
  if (kind == ScheduleKind::kConstant && start != end) {
    return "a constant schedule needs equal start and end values";
  }
  return {};
}

}  // namespace mf::curriculum
