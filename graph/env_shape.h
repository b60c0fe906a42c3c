// EnvShape: what an environment resource tells the resources built on it (policies, critics,
// rollout buffers) about itself, as data: agents, parallel envs, episode length, the per-agent
// observation row as a list of entity segments, the global state width and the action space.
// An env resource provides it under EnvShape::kInterfaceId (contract `provides`, and
// find_interface returning its EnvShape); dependents read it with
// ResourceContext::dependency<EnvShape>("env") instead of repeating the env's defaults.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace mf {

// What one observation segment holds. Offsets are relative to the observing agent i.
enum class ObsSegmentKind : uint8_t {
  kOwnVelocity,       // v_i
  kOwnPosition,       // p_i
  kLandmarkOffset,    // one entry per landmark k: l_k - p_i
  kOtherAgentOffset,  // one entry per other agent j != i (in index order): p_j - p_i
  kCommunication,     // one entry per other agent: its communication channel
};
std::string_view obs_segment_kind_name(ObsSegmentKind kind);  // "own_velocity", ...

// `count` entries of `width` floats each, starting at `offset` of the agent's observation row.
struct ObsSegment {
  ObsSegmentKind kind = ObsSegmentKind::kOwnVelocity;
  int offset = 0;
  int count = 1;
  int width = 2;
  int size() const { return count * width; }
};

enum class ActionKind : uint8_t { kDiscrete, kContinuous };

struct ActionSpace {
  ActionKind kind = ActionKind::kDiscrete;
  int actions = 0;  // discrete: the number of actions (0 .. actions-1)
  int dim = 0;      // continuous: floats per agent, each in [low, high]
  float low = 0.0f, high = 1.0f;
};

struct EnvShape {
  static constexpr std::string_view kInterfaceId = "mf.env_shape";

  int agents = 0;  // N
  int envs = 0;    // E
  // Data-parallel training: these E envs are envs [first_env, first_env + E) of the job's
  // job_envs (one process: 0 and E).
  int first_env = 0;
  int job_envs = 0;
  int episode_length = 0;              // steps before truncation (max_cycles)
  int obs_width = 0;                   // floats per agent observation row
  std::vector<ObsSegment> obs_layout;  // in offset order, tiling [0, obs_width)
  int state_width = 0;                 // floats of the global state of one env
  ActionSpace action;

  // The first segment of `kind`, or nullptr.
  const ObsSegment* find_segment(ObsSegmentKind kind) const {
    for (const auto& s : obs_layout)
      if (s.kind == kind) return &s;
    return nullptr;
  }
  // "" when consistent (positive sizes, segments contiguous from 0 to obs_width, an action space
  // of positive size); else the first problem.
  std::string check() const;
};

}  // namespace mf
