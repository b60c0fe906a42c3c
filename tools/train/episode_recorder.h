// Recording of evaluation episodes for replays (marlflow eval --record K): after every tick of
// the step graph, the agents' and landmarks' positions (from the observation, by the env's
// observation layout), the actions and, where the pipeline has them, the communication edges
// and message symbols of the first K envs. The taps are found by the shipped pipelines' node
// ids: observe.obs and act.actions (required), message_pass.adjacency and
// message_pass.symbols (GACRL; optional).
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "base/status.h"
#include "graph/env_shape.h"
#include "graph/runtime.h"

namespace mf::train {

class EpisodeRecorder {
 public:
  // Binds the taps of `runtime`'s graph "step" and its env's observation layout; an error
  // names what is missing. `episodes` <= the env's envs.
  static Result<EpisodeRecorder> create(const Runtime& runtime, int episodes);
  // After tick `step` of graph `graph` (only the step graph records).
  void capture(int graph, int64_t step);
  // {"agents", "landmarks", "episode_length", "episodes": [{"env", "landmarks": [[x, y]...],
  //  "frames": [{"step", "agents": [[x, y]...], "actions": [...], "edges": [[j, i]...],
  //  "symbols": [...]}]}]} (edges and symbols only when tapped; an edge j -> i: i hears j).
  nlohmann::ordered_json json() const;

 private:
  EpisodeRecorder() = default;
  int step_graph_ = -1, episodes_ = 0, agents_ = 0, landmarks_ = 0, length_ = 0;
  EnvShape env_;
  int own_position_ = 0, landmark_offset_ = 0;
  const Value *obs_ = nullptr, *actions_ = nullptr, *adjacency_ = nullptr, *symbols_ = nullptr;
  std::vector<nlohmann::ordered_json> frames_;  // per recorded env
  std::vector<nlohmann::ordered_json> landmarks_of_;
};

}  // namespace mf::train
