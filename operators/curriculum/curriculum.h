// A curriculum: several named schedules (e.g. local_ratio 1.0 -> 0.5 and coverage_threshold
// 0.5 -> 0.15) advanced by training episode, configurable from JSON.
//
// JSON (the params of a `curriculum.schedule` resource, see curriculum_ops.h):
//   {"kind": "linear", "episodes": 1500,
//    "local_ratio": [1.0, 0.5], "coverage_threshold": [0.5, 0.15]}
// Top-level keys:
//   kind            "linear" (default) | "exponential" | "constant": kind of the [v0, v1] values
//   episodes        training run length; the default E_decay (and T = episodes / 5)
//   decay_episodes  E_decay of linear schedules (default: episodes)
//   time_constant   T of exponential schedules (default: episodes / 5)
// Every other key names a schedule, given as
//   [v0, v1]        using the top-level kind and parameters,
//   a number        constant, or
//   {"kind": "exponential", "values": [v0, v1], "time_constant": 300}  (per-value kind;
//                   "decay_episodes" / "time_constant" override the top-level ones).
// Known ranges: local_ratio in [0, 1]; coverage_threshold > 0.
// Evaluation always uses final_values() (v1 of every schedule).
// Each schedule is an mf::Schedule (base/schedule.h) of kind linear, exponential or constant; its
// one `span` field is E_decay for linear and T for exponential schedules.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "base/schedule.h"

namespace mf::curriculum {

struct CurriculumParse;

class Curriculum {
 public:
  Curriculum() = default;

  // Parses and validates the JSON above. `default_kind` (linear, exponential or constant)
  // applies when "kind" is absent.
  static CurriculumParse from_json(const nlohmann::json& params,
                                   ScheduleKind default_kind = ScheduleKind::kLinear);
  static CurriculumParse from_json_text(std::string_view text,
                                        ScheduleKind default_kind = ScheduleKind::kLinear);

  // Adds (or replaces) a schedule; returns an error message naming `name` if it is invalid or
  // of a kind the curriculum has no JSON form for (cosine, piecewise).
  std::string add(std::string name, const Schedule& schedule);

  size_t size() const { return names_.size(); }
  const std::vector<std::string>& names() const { return names_; }
  const std::vector<Schedule>& schedules() const { return schedules_; }
  std::optional<size_t> index_of(std::string_view name) const;
  bool contains(std::string_view name) const { return index_of(name).has_value(); }
  // Error naming the first missing schedule, or empty when all are present.
  std::string require(const std::vector<std::string>& names) const;

  // Values of all schedules (in names() order) at training episode `episode`.
  std::vector<double> values_at(int64_t episode) const;
  // Writes values_at(episode) into out[0..size()) without allocating.
  void values_at(int64_t episode, double* out) const;
  // Value of one schedule; precondition: contains(name).
  double value_at(std::string_view name, int64_t episode) const;
  // The values used for evaluation: v1 of every schedule.
  std::vector<double> final_values() const;
  double final_value(std::string_view name) const;

  // Training progress: the number of completed training episodes.
  int64_t episode() const { return episode_; }
  void set_episode(int64_t episode) { episode_ = episode < 0 ? 0 : episode; }
  void advance(int64_t episodes = 1) { set_episode(episode_ + episodes); }
  std::vector<double> current_values() const { return values_at(episode_); }
  double current_value(std::string_view name) const { return value_at(name, episode_); }

  // Resolved configuration (every schedule as an object); parses back to an equal curriculum.
  nlohmann::json to_json() const;
  // Training state: {"episode": e, "schedules": [names...]}.
  nlohmann::json save_state() const;
  // Restores save_state(); refuses (message, state unchanged) if the schedule names differ.
  std::string load_state(const nlohmann::json& state);

 private:
  std::vector<std::string> names_;
  std::vector<Schedule> schedules_;
  int64_t episode_ = 0;
};

// Result of parsing: a value, or an error message that starts with the JSON pointer of the
// offending field (e.g. "/local_ratio/1: expected a number, got string").
struct CurriculumParse {
  std::optional<Curriculum> value;  // set when ok()
  std::string error;
  bool ok() const { return error.empty(); }
};

}  // namespace mf::curriculum
