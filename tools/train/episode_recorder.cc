#include "tools/train/episode_recorder.h"

#include "graph/pipeline.h"

namespace mf::train {

using ojson = nlohmann::ordered_json;

Result<EpisodeRecorder> EpisodeRecorder::create(const Runtime& rt, int episodes) {
  EpisodeRecorder r;
  const Pipeline& p = rt.pipeline();
  r.step_graph_ = p.graph_index("step");
  if (r.step_graph_ < 0) return Status::error("recording: the pipeline has no graph 'step'");
  const EnvShape* env = nullptr;
  for (const auto& rs : p.resources)
    if (const EnvShape* s = interface_cast<EnvShape>(rt.resource(rs.name))) env = s;
  if (env == nullptr) return Status::error("recording: no resource provides an env shape");
  r.env_ = *env;
  const ObsSegment* pos = env->find_segment(ObsSegmentKind::kOwnPosition);
  const ObsSegment* lm = env->find_segment(ObsSegmentKind::kLandmarkOffset);
  if (pos == nullptr || lm == nullptr)
    return Status::error("recording: the env's observation has no own position or landmarks");
  r.own_position_ = pos->offset;
  r.landmark_offset_ = lm->offset;
  r.landmarks_ = lm->count;
  r.agents_ = env->agents;
  r.length_ = env->episode_length;
  if (episodes < 1 || episodes > env->envs)
    return Status::error("recording: " + std::to_string(episodes) +
                         " episodes asked, the evaluation steps " + std::to_string(env->envs) +
                         " envs at once (record 1 .. " + std::to_string(env->envs) + ")");
  r.episodes_ = episodes;
  r.obs_ = rt.output("step", "observe", "obs");
  r.actions_ = rt.output("step", "act", "actions");
  if (r.obs_ == nullptr || r.actions_ == nullptr)
    return Status::error(
        "recording: the step graph needs nodes 'observe' (port obs) and 'act' (port actions)");
  r.adjacency_ = rt.output("step", "message_pass", "adjacency");
  r.symbols_ = rt.output("step", "message_pass", "symbols");
  r.frames_.assign(static_cast<size_t>(episodes), ojson::array());
  r.landmarks_of_.assign(static_cast<size_t>(episodes), ojson::array());
  return r;
}

void EpisodeRecorder::capture(int graph, int64_t step) {
  if (graph != step_graph_) return;
  const int N = agents_, W = env_.obs_width;
  const float* obs = obs_->tensor.f32();
  const int32_t* act = actions_->tensor.i32();
  for (int e = 0; e < episodes_; ++e) {
    ojson f = ojson::object();
    f["step"] = step;
    ojson agents = ojson::array(), actions = ojson::array();
    for (int i = 0; i < N; ++i) {
      const float* o = obs + static_cast<int64_t>(e * N + i) * W;
      agents.push_back({o[own_position_], o[own_position_ + 1]});
      actions.push_back(act[e * N + i]);
    }
    if (step == 0) {  // landmarks do not move: agent 0's position plus its offsets
      const float* o = obs + static_cast<int64_t>(e * N) * W;
      for (int l = 0; l < landmarks_; ++l)
        landmarks_of_[static_cast<size_t>(e)].push_back(
            {o[own_position_] + o[landmark_offset_ + 2 * l],
             o[own_position_ + 1] + o[landmark_offset_ + 2 * l + 1]});
    }
    f["agents"] = std::move(agents);
    f["actions"] = std::move(actions);
    if (adjacency_ != nullptr) {
      const float* a = adjacency_->tensor.f32() + static_cast<int64_t>(e) * N * N;
      ojson edges = ojson::array();
      for (int i = 0; i < N; ++i)
        for (int j = 0; j < N; ++j)
          if (a[i * N + j] != 0.0f) edges.push_back({j, i});
      f["edges"] = std::move(edges);
    }
    if (symbols_ != nullptr) {
      ojson sym = ojson::array();
      for (int i = 0; i < N; ++i) sym.push_back(symbols_->tensor.i32()[e * N + i]);
      f["symbols"] = std::move(sym);
    }
    frames_[static_cast<size_t>(e)].push_back(std::move(f));
  }
}

ojson EpisodeRecorder::json() const {
  ojson eps = ojson::array();
  for (int e = 0; e < episodes_; ++e)
    eps.push_back({{"env", e},
                   {"landmarks", landmarks_of_[static_cast<size_t>(e)]},
                   {"frames", frames_[static_cast<size_t>(e)]}});
  return {{"agents", agents_},
          {"landmarks", landmarks_},
          {"episode_length", length_},
          {"episodes", std::move(eps)}};
}

}  // namespace mf::train
