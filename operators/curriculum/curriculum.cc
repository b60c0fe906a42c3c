#include "operators/curriculum/curriculum.h"

#include <cmath>
#include <utility>

namespace mf::curriculum {
namespace {

using nlohmann::json;

// Concatenation by appending (avoids GCC 12's false -Wrestrict on "literal" + temporary).
template <typename... Parts>
std::string cat(const Parts&... parts) {
  std::string out;
  (out.append(std::string_view(parts)), ...);
  return out;
}

std::string at(const std::string& pointer, const std::string& message) {
  return (pointer.empty() ? std::string("/") : pointer) + ": " + message;
}

// "/" + key as a JSON pointer token, with '~' and '/' escaped (RFC 6901).
std::string escape_token(std::string_view key) {
  std::string out = "/";
  for (char c : key) {
    if (c == '~') {
      out += "~0";
    } else if (c == '/') {
      out += "~1";
    } else {
      out += c;
    }
  }
  return out;
}

bool is_integral_number(const json& v) {
  if (v.is_number_integer()) return true;
  if (!v.is_number_float()) return false;
  const double d = v.get<double>();
  return std::isfinite(d) && std::floor(d) == d;
}

// Parses an optional positive number field of `obj`; `present` tells whether it was given.
std::string read_positive(const json& obj, const char* key, const std::string& pointer,
                          bool require_integer, double* out, bool* present) {
  *present = false;
  auto it = obj.find(key);
  if (it == obj.end()) return {};
  const std::string where = pointer + "/" + key;
  if (!it->is_number() || (require_integer && !is_integral_number(*it))) {
    return at(where, std::string("expected a positive ") +
                         (require_integer ? "integer" : "number") + ", got " + it->type_name() +
                         (it->is_number() ? cat(" ", it->dump()) : std::string()));
  }
  const double v = it->get<double>();
  if (!(v > 0.0) || !std::isfinite(v)) {
    return at(where, std::string("expected a positive ") +
                         (require_integer ? "integer" : "number") + ", got " + it->dump());
  }
  *out = v;
  *present = true;
  return {};
}

// Parses [v0, v1].
std::string read_pair(const json& v, const std::string& pointer, double* v0, double* v1) {
  if (!v.is_array() || v.size() != 2) {
    return at(pointer, std::string("expected [start, end] (two numbers), got ") +
                           (v.is_array() ? cat("an array of ", std::to_string(v.size()), " values")
                                         : std::string(v.type_name())));
  }
  for (size_t k = 0; k < 2; ++k) {
    if (!v[k].is_number()) {
      return at(pointer + "/" + std::to_string(k),
                std::string("expected a number, got ") + v[k].type_name());
    }
  }
  *v0 = v[0].get<double>();
  *v1 = v[1].get<double>();
  return {};
}

// Range rules for the schedules the pipelines know by name.
std::string check_range(std::string_view name, double v, const std::string& pointer) {
  if (name == "local_ratio" && !(v >= 0.0 && v <= 1.0)) {
    return at(pointer, cat("local_ratio must lie in [0, 1], got ", json(v).dump()));
  }
  if (name == "coverage_threshold" && !(v > 0.0)) {
    return at(pointer, cat("coverage_threshold must be positive, got ", json(v).dump()));
  }
  return {};
}

// The kinds a curriculum accepts (its JSON names only these three; cosine and piecewise schedules
// have no curriculum form).
bool curriculum_kind(ScheduleKind kind) {
  return kind == ScheduleKind::kLinear || kind == ScheduleKind::kExponential ||
         kind == ScheduleKind::kConstant;
}

// Schedule::check() in the curriculum's own words: a linear schedule's span is its
// "decay_episodes" and an exponential's its "time_constant", the keys the curriculum JSON uses.
std::string check_schedule(const Schedule& s) {
  if (!curriculum_kind(s.kind)) {
    return cat("a curriculum schedule is linear, exponential or constant, got ", to_string(s.kind));
  }
  if (s.kind != ScheduleKind::kConstant && std::isfinite(s.start) && std::isfinite(s.end) &&
      !(s.span > 0.0 && std::isfinite(s.span))) {
    return s.kind == ScheduleKind::kLinear ? "decay_episodes must be a positive number"
                                           : "time_constant must be a positive number";
  }
  return s.check();
}

struct Defaults {
  ScheduleKind kind = ScheduleKind::kLinear;
  bool has_episodes = false;
  double episodes = 0.0;
  bool has_decay = false;
  double decay_episodes = 0.0;
  bool has_time_constant = false;
  double time_constant = 0.0;
};

// Completes a schedule of `kind` from [v0, v1] and the (possibly overridden) parameters.
std::string build(ScheduleKind kind, double v0, double v1, const Defaults& d,
                  const std::string& pointer, Schedule* out) {
  switch (kind) {
    case ScheduleKind::kLinear: {
      double decay = 0.0;
      if (d.has_decay) {
        decay = d.decay_episodes;
      } else if (d.has_episodes) {
        decay = d.episodes;
      } else {
        return at(pointer, "a linear schedule needs \"episodes\" or \"decay_episodes\"");
      }
      *out = Schedule::linear(v0, v1, decay);
      break;
    }
    case ScheduleKind::kExponential: {
      double t = 0.0;
      if (d.has_time_constant) {
        t = d.time_constant;
      } else if (d.has_episodes) {
        t = d.episodes / 5.0;
      } else {
        return at(pointer, "an exponential schedule needs \"time_constant\" or \"episodes\"");
      }
      *out = Schedule::exponential(v0, v1, t);
      break;
    }
    case ScheduleKind::kConstant:
      if (v0 != v1) {
        return at(pointer, cat("a constant schedule needs equal start and end values, got [",
                               json(v0).dump(), ", ", json(v1).dump(), "]"));
      }
      *out = Schedule::constant(v0);
      break;
    case ScheduleKind::kCosine:
    case ScheduleKind::kPiecewise:
      return at(pointer, cat("a curriculum schedule is linear, exponential or constant, got ",
                             to_string(kind)));
  }
  std::string problem = check_schedule(*out);
  return problem.empty() ? problem : at(pointer, problem);
}

std::string parse_kind(const json& v, const std::string& pointer, ScheduleKind* kind) {
  if (!v.is_string()) {
    return at(pointer, std::string("expected a string (\"linear\", \"exponential\" or "
                                   "\"constant\"), got ") +
                           v.type_name());
  }
  const std::string text = v.get<std::string>();
  if (!parse_schedule_kind(text, kind) || !curriculum_kind(*kind)) {
    return at(pointer, "unknown schedule kind \"" + text +
                           "\" (expected \"linear\", \"exponential\" or \"constant\")");
  }
  return {};
}

std::string parse_value(const std::string& name, const json& v, const Defaults& top,
                        const std::string& pointer, Schedule* out) {
  double v0 = 0.0;
  double v1 = 0.0;
  std::string values_pointer = pointer;
  ScheduleKind kind = top.kind;
  Defaults d = top;
  bool pair = true;
  if (v.is_number()) {
    v0 = v1 = v.get<double>();
    kind = ScheduleKind::kConstant;
    pair = false;
  } else if (v.is_array()) {
    if (std::string e = read_pair(v, pointer, &v0, &v1); !e.empty()) return e;
  } else if (v.is_object()) {
    for (const auto& [key, item] : v.items()) {
      if (key != "kind" && key != "values" && key != "decay_episodes" && key != "time_constant") {
        return at(pointer + escape_token(key),
                  "unknown key (expected \"kind\", \"values\", \"decay_episodes\" or "
                  "\"time_constant\")");
      }
    }
    if (auto it = v.find("kind"); it != v.end()) {
      if (std::string e = parse_kind(*it, pointer + "/kind", &kind); !e.empty()) return e;
    }
    auto values = v.find("values");
    if (values == v.end()) return at(pointer, "missing \"values\": [start, end]");
    values_pointer = pointer + "/values";
    if (values->is_number() && kind == ScheduleKind::kConstant) {
      v0 = v1 = values->get<double>();
      pair = false;
    } else if (std::string e = read_pair(*values, values_pointer, &v0, &v1); !e.empty()) {
      return e;
    }
    double x = 0.0;
    bool present = false;
    if (std::string e = read_positive(v, "decay_episodes", pointer, false, &x, &present);
        !e.empty()) {
      return e;
    }
    if (present) {
      d.has_decay = true;
      d.decay_episodes = x;
    }
    if (std::string e = read_positive(v, "time_constant", pointer, false, &x, &present);
        !e.empty()) {
      return e;
    }
    if (present) {
      d.has_time_constant = true;
      d.time_constant = x;
    }
  } else {
    return at(pointer, std::string("expected a schedule ([start, end], a number, or an object "
                                   "with \"values\"), got ") +
                           v.type_name());
  }
  if (std::string e = check_range(name, v0, pair ? values_pointer + "/0" : values_pointer);
      !e.empty()) {
    return e;
  }
  if (std::string e = check_range(name, v1, pair ? values_pointer + "/1" : values_pointer);
      !e.empty()) {
    return e;
  }
  return build(kind, v0, v1, d, pointer, out);
}

}  // namespace

CurriculumParse Curriculum::from_json(const json& params, ScheduleKind default_kind) {
  CurriculumParse result;
  if (!params.is_object()) {
    result.error = at("", std::string("expected an object, got ") + params.type_name());
    return result;
  }
  Defaults d;
  d.kind = default_kind;
  if (auto it = params.find("kind"); it != params.end()) {
    if (std::string e = parse_kind(*it, "/kind", &d.kind); !e.empty()) {
      result.error = e;
      return result;
    }
  }
  if (std::string e = read_positive(params, "episodes", "", true, &d.episodes, &d.has_episodes);
      !e.empty()) {
    result.error = e;
    return result;
  }
  if (std::string e =
          read_positive(params, "decay_episodes", "", false, &d.decay_episodes, &d.has_decay);
      !e.empty()) {
    result.error = e;
    return result;
  }
  if (std::string e =
          read_positive(params, "time_constant", "", false, &d.time_constant, &d.has_time_constant);
      !e.empty()) {
    result.error = e;
    return result;
  }
  Curriculum c;
  for (const auto& [key, value] : params.items()) {
    if (key == "kind" || key == "episodes" || key == "decay_episodes" || key == "time_constant") {
      continue;
    }
    Schedule s;
    if (std::string e = parse_value(key, value, d, escape_token(key), &s); !e.empty()) {
      result.error = e;
      return result;
    }
    c.names_.push_back(key);
    c.schedules_.push_back(s);
  }
  if (c.names_.empty()) {
    result.error = at("", "no schedules given (e.g. \"local_ratio\": [1.0, 0.5])");
    return result;
  }
  result.value = std::move(c);
  return result;
}

CurriculumParse Curriculum::from_json_text(std::string_view text, ScheduleKind default_kind) {
  json parsed = json::parse(text.begin(), text.end(), nullptr, /*allow_exceptions=*/false);
  if (parsed.is_discarded()) {
    CurriculumParse result;
    result.error = at("", "not valid JSON");
    return result;
  }
  return from_json(parsed, default_kind);
}

std::string Curriculum::add(std::string name, const Schedule& schedule) {
  const std::string pointer = escape_token(name);
  if (std::string problem = check_schedule(schedule); !problem.empty()) return at(pointer, problem);
  if (std::string e = check_range(name, schedule.start, pointer + "/values/0"); !e.empty()) {
    return e;
  }
  if (std::string e = check_range(name, schedule.end, pointer + "/values/1"); !e.empty()) {
    return e;
  }
  if (auto i = index_of(name)) {
    schedules_[*i] = schedule;
  } else {
    names_.push_back(std::move(name));
    schedules_.push_back(schedule);
  }
  return {};
}

std::optional<size_t> Curriculum::index_of(std::string_view name) const {
  for (size_t i = 0; i < names_.size(); ++i) {
    if (names_[i] == name) return i;
  }
  return std::nullopt;
}

std::string Curriculum::require(const std::vector<std::string>& names) const {
  for (const std::string& name : names) {
    if (!contains(name)) {
      return at(escape_token(name), "missing schedule \"" + name + "\"");
    }
  }
  return {};
}

std::vector<double> Curriculum::values_at(int64_t episode) const {
  std::vector<double> out(schedules_.size());
  values_at(episode, out.data());
  return out;
}

void Curriculum::values_at(int64_t episode, double* out) const {
  for (size_t i = 0; i < schedules_.size(); ++i) out[i] = schedules_[i].value_at(episode);
}

double Curriculum::value_at(std::string_view name, int64_t episode) const {
  return schedules_[*index_of(name)].value_at(episode);
}

std::vector<double> Curriculum::final_values() const {
  std::vector<double> out;
  out.reserve(schedules_.size());
  for (const Schedule& s : schedules_) out.push_back(s.final_value());
  return out;
}

double Curriculum::final_value(std::string_view name) const {
  return schedules_[*index_of(name)].final_value();
}

json Curriculum::to_json() const {
  json out = json::object();
  for (size_t i = 0; i < names_.size(); ++i) {
    const Schedule& s = schedules_[i];
    if (s.kind == ScheduleKind::kConstant) {
      out[names_[i]] = s.start;
      continue;
    }
    json item = {{"kind", std::string(to_string(s.kind))}, {"values", {s.start, s.end}}};
    // One span field holds both: the linear decay length and the exponential time constant.
    if (s.kind == ScheduleKind::kLinear) item["decay_episodes"] = s.span;
    if (s.kind == ScheduleKind::kExponential) item["time_constant"] = s.span;
    out[names_[i]] = std::move(item);
  }
  return out;
}

json Curriculum::save_state() const {
  return {{"episode", episode_}, {"schedules", names_}};
}

std::string Curriculum::load_state(const json& state) {
  if (!state.is_object())
    return at("", std::string("expected an object, got ") + state.type_name());
  auto ep = state.find("episode");
  if (ep == state.end()) return at("", "missing \"episode\"");
  if (!ep->is_number_integer() || ep->get<int64_t>() < 0) {
    return at("/episode", cat("expected a non-negative integer, got ", ep->dump()));
  }
  auto names = state.find("schedules");
  if (names == state.end()) return at("", "missing \"schedules\"");
  if (!names->is_array()) {
    return at("/schedules", std::string("expected an array of names, got ") + names->type_name());
  }
  std::vector<std::string> saved;
  for (size_t i = 0; i < names->size(); ++i) {
    if (!(*names)[i].is_string()) {
      return at(cat("/schedules/", std::to_string(i)), "expected a string");
    }
    saved.push_back((*names)[i].get<std::string>());
  }
  if (saved != names_) {
    return at("/schedules", cat("saved schedules ", json(saved).dump(),
                                " do not match this curriculum's ", json(names_).dump()));
  }
  episode_ = ep->get<int64_t>();
  return {};
}

}  // namespace mf::curriculum
