#include "base/schedule.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "base/portable_math.h"

namespace mf {

namespace {

constexpr std::pair<ScheduleKind, std::string_view> kKindNames[] = {
    {ScheduleKind::kConstant, "constant"},       {ScheduleKind::kLinear, "linear"},
    {ScheduleKind::kExponential, "exponential"}, {ScheduleKind::kCosine, "cosine"},
    {ScheduleKind::kPiecewise, "piecewise"},
};

bool positive_finite(double x) {
  return x > 0.0 && std::isfinite(x);
}

}  // namespace

std::string_view to_string(ScheduleKind kind) {
  for (const auto& [k, name] : kKindNames)
    if (k == kind) return name;
  return "unknown";
}

bool parse_schedule_kind(std::string_view text, ScheduleKind* kind) {
  for (const auto& [k, name] : kKindNames) {
    if (name == text) {
      *kind = k;
      return true;
    }
  }
  return false;
}

Schedule Schedule::constant(double v) {
  Schedule s;
  s.start = s.end = v;
  return s;
}

Schedule Schedule::linear(double v0, double v1, double span) {
  Schedule s;
  s.kind = ScheduleKind::kLinear;
  s.start = v0;
  s.end = v1;
  s.span = span;
  return s;
}

Schedule Schedule::exponential(double v0, double v1, double time_constant) {
  Schedule s = linear(v0, v1, time_constant);
  s.kind = ScheduleKind::kExponential;
  return s;
}

Schedule Schedule::cosine(double v0, double v1, double span) {
  Schedule s = linear(v0, v1, span);
  s.kind = ScheduleKind::kCosine;
  return s;
}

Schedule Schedule::piecewise(std::vector<std::pair<double, double>> points) {
  Schedule s;
  s.kind = ScheduleKind::kPiecewise;
  if (!points.empty()) {
    s.start = points.front().second;
    s.end = points.back().second;
  }
  s.points = std::move(points);
  return s;
}

double Schedule::value_at(double position) const {
  const double x = std::max(position, 0.0);
  switch (kind) {
    case ScheduleKind::kConstant:
      return start;
    case ScheduleKind::kLinear:
      // This exact expression is the one every earlier schedule used (bitwise-equal results).
      return start + (end - start) * std::min(1.0, x / span);
    case ScheduleKind::kExponential:
      return end + (start - end) * pmath::exp(-x / span);
    case ScheduleKind::kCosine:
      return end + (start - end) * 0.5 * (1.0 + pmath::cos_2pi(0.5 * std::min(1.0, x / span)));
    case ScheduleKind::kPiecewise: {
      if (points.empty()) return 0.0;
      if (x <= points.front().first) return points.front().second;
      for (size_t k = 1; k < points.size(); ++k) {
        const auto& [x0, v0] = points[k - 1];
        const auto& [x1, v1] = points[k];
        // std::lerp is exact at both ends, so the schedule passes through every point
        // (v0 + (v1 - v0) * 1 need not round to v1).
        if (x <= x1) return x1 == x0 ? v1 : std::lerp(v0, v1, (x - x0) / (x1 - x0));
      }
      return points.back().second;
    }
  }
  return start;
}

double Schedule::final_value() const {
  if (kind == ScheduleKind::kPiecewise) return points.empty() ? 0.0 : points.back().second;
  return end;
}

std::string Schedule::check() const {
  if (kind == ScheduleKind::kPiecewise) {
    if (points.empty()) return "a piecewise schedule needs at least one point";
    for (size_t k = 0; k < points.size(); ++k) {
      if (!std::isfinite(points[k].first) || !std::isfinite(points[k].second))
        return "point " + std::to_string(k) + " is not finite";
      if (k > 0 && points[k].first < points[k - 1].first)
        return "points must be sorted by position (point " + std::to_string(k) + ")";
    }
    return {};
  }
  if (!std::isfinite(start) || !std::isfinite(end)) return "start and end values must be finite";
  if (kind == ScheduleKind::kConstant && start != end)
    return "a constant schedule needs equal start and end values";
  // Named after the field (and the JSON key) it checks, whatever the kind calls it.
  if (kind != ScheduleKind::kConstant && !positive_finite(span))
    return "span must be a positive number";
  return {};
}

Result<Schedule> schedule_from_json(const nlohmann::json& j, const std::string& pointer) {
  auto err = [&](const std::string& where, const std::string& what) {
    return Status::error((where.empty() ? pointer : pointer + "/" + where) + ": " + what);
  };
  if (j.is_number()) return Schedule::constant(j.get<double>());
  if (!j.is_object())
    return err("", std::string("expected a number or a schedule object, found ") + j.type_name());
  for (const auto& [key, v] : j.items()) {
    (void)v;
    if (key != "kind" && key != "values" && key != "span" && key != "points")
      return err(key, "unknown key (expected kind, values, span or points)");
  }
  const auto kind_it = j.find("kind");
  if (kind_it == j.end() || !kind_it->is_string())
    return err("kind", "expected one of constant, linear, exponential, cosine, piecewise");
  ScheduleKind kind;
  if (!parse_schedule_kind(kind_it->get<std::string>(), &kind))
    return err("kind", "unknown kind '" + kind_it->get<std::string>() +
                           "' (expected constant, linear, exponential, cosine or piecewise)");
  Schedule s;
  if (kind == ScheduleKind::kPiecewise) {
    const auto p = j.find("points");
    if (p == j.end() || !p->is_array() || p->empty())
      return err("points", "expected an array of [position, value] pairs");
    std::vector<std::pair<double, double>> pts;
    for (size_t k = 0; k < p->size(); ++k) {
      const auto& e = (*p)[k];
      if (!e.is_array() || e.size() != 2 || !e[0].is_number() || !e[1].is_number())
        return err("points/" + std::to_string(k), "expected [position, value]");
      pts.emplace_back(e[0].get<double>(), e[1].get<double>());
    }
    s = Schedule::piecewise(std::move(pts));
  } else {
    const auto v = j.find("values");
    if (v == j.end()) return err("values", "missing: expected [start, end]");
    double v0, v1;
    if (v->is_number() && kind == ScheduleKind::kConstant) {
      v0 = v1 = v->get<double>();
    } else if (v->is_array() && v->size() == 2 && (*v)[0].is_number() && (*v)[1].is_number()) {
      v0 = (*v)[0].get<double>();
      v1 = (*v)[1].get<double>();
    } else {
      return err("values", "expected [start, end] (two numbers)");
    }
    double span = 1.0;
    if (kind != ScheduleKind::kConstant) {
      const auto sp = j.find("span");
      if (sp == j.end() || !sp->is_number()) return err("span", "expected a positive number");
      span = sp->get<double>();
    }
    switch (kind) {
      case ScheduleKind::kConstant:
        s = Schedule::constant(v0);
        s.end = v1;  // check() refuses v0 != v1
        break;
      case ScheduleKind::kLinear:
        s = Schedule::linear(v0, v1, span);
        break;
      case ScheduleKind::kExponential:
        s = Schedule::exponential(v0, v1, span);
        break;
      case ScheduleKind::kCosine:
        s = Schedule::cosine(v0, v1, span);
        break;
      case ScheduleKind::kPiecewise:
        break;
    }
  }
  if (std::string e = s.check(); !e.empty()) return err("", e);
  return s;
}

nlohmann::json schedule_to_json(const Schedule& s) {
  nlohmann::json j;
  j["kind"] = std::string(to_string(s.kind));
  if (s.kind == ScheduleKind::kPiecewise) {
    j["points"] = nlohmann::json::array();
    for (const auto& [x, v] : s.points) j["points"].push_back({x, v});
    return j;
  }
  j["values"] = {s.start, s.end};
  if (s.kind != ScheduleKind::kConstant) j["span"] = s.span;
  return j;
}

}  // namespace mf
