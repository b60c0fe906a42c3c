#include "graph/env_shape.h"

namespace mf {

std::string_view obs_segment_kind_name(ObsSegmentKind kind) {
  switch (kind) {
    case ObsSegmentKind::kOwnVelocity:
      return "own_velocity";
    case ObsSegmentKind::kOwnPosition:
      return "own_position";
    case ObsSegmentKind::kLandmarkOffset:
      return "landmark_offset";
    case ObsSegmentKind::kOtherAgentOffset:
      return "other_agent_offset";
    case ObsSegmentKind::kCommunication:
      return "communication";
  }
  return "?";
}

std::string EnvShape::check() const {
  if (agents < 1 || envs < 1 || episode_length < 1)
    return "agents, envs and episode_length must be >= 1, found " + std::to_string(agents) + ", " +
           std::to_string(envs) + ", " + std::to_string(episode_length);
  int next = 0;
  for (const auto& s : obs_layout) {
    const std::string name(obs_segment_kind_name(s.kind));
    if (s.offset != next)
      return "observation segment " + name + " starts at " + std::to_string(s.offset) +
             ", expected " + std::to_string(next) + " (segments must be contiguous)";
    if (s.count < 0 || s.width < 1)
      return "observation segment " + name + " has count " + std::to_string(s.count) +
             " and width " + std::to_string(s.width);
    next += s.size();
  }
  if (next != obs_width)
    return "observation segments cover " + std::to_string(next) + " floats, obs_width is " +
           std::to_string(obs_width);
  if (state_width < 1) return "state_width must be >= 1";
  if (action.kind == ActionKind::kDiscrete ? action.actions < 1 : action.dim < 1)
    return "the action space is empty";
  return "";
}

}  // namespace mf
