// TrainSession: a training run in memory — one Runtime driven one schedule episode at a time,
// its counters (summed over the runtime's CounterSource resources), checkpoints of its whole
// state (atomic, checksummed; see checkpoint.h) and hot swaps to another plugin at an episode
// boundary. `marlflow train`, `marlflow bench train` and the tests drive it.
#pragma once

#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "base/state_dict.h"
#include "base/status.h"
#include "graph/pipeline.h"
#include "graph/plugin_loader.h"
#include "graph/plugin_swap.h"
#include "graph/registry.h"
#include "graph/runtime.h"

namespace mf::train {

struct Counters {
  int64_t env_steps = 0;    // one env step = every agent of one env acts once
  int64_t agent_steps = 0;  // env_steps x agents
  int64_t gradient_steps =
      0;                 // optimiser steps, summed over every trained network (actor + critic)
  int64_t episodes = 0;  // finished single-env training episodes
};

struct SessionOptions {
  std::optional<int> threads;  // overrides the pipeline's
  ExecutorKind executor = ExecutorKind::kTbb;
  // Numerical faults stop run_episode at once: after every tick, a NaN or an infinity in any
  // node's f32 tensor or f64 scalar output (observations, actions, losses, gradient norms ...);
  // after every tick of an update graph (one the schedule runs once per episode or every K
  // episodes), in the f32 state of every resource its nodes write (the parameters). The error
  // names the graph, node and port or resource and tensor, the tick and the element. Read only.
  bool check_finite = true;
  // The ranks of the data-parallel job this session is one of (null: a single process); see
  // RuntimeOptions::collective.
  std::shared_ptr<Collective> collective;
};

class TrainSession {
 public:
  static Result<std::unique_ptr<TrainSession>> create(std::shared_ptr<const Pipeline> pipeline,
                                                      const SessionOptions& options = {});
  Runtime& runtime() { return *runtime_; }
  const Runtime& runtime() const { return *runtime_; }
  const Pipeline& pipeline() const { return *pipeline_; }
  int64_t next_episode() const { return next_; }  // schedule episodes finished so far
  int64_t total_episodes() const;                 // pipeline.schedule.episodes
  bool done() const { return next_ >= total_episodes(); }
  Status run_episode();  // schedule episode next_episode() incl. its every-K graphs
  Counters counters() const;
  double train_seconds() const { return train_seconds_; }  // wall seconds inside run_episode
  // Whether graph g is an update graph: one the schedule runs once per episode (repeat 1) or in
  // an every-K entry (what the finiteness check and losses.csv, update_log.h, go by).
  bool update_graph(int g) const { return writes_.at(static_cast<size_t>(g)).update; }

  // The whole state: runtime state ("resources.*", "nodes.*") plus "session.*" (next episode,
  // ticks, train seconds) and, when given, `extra` under "run.*" (e.g. the metrics.csv length).
  Status save_state(StateDict& out, const StateDict* extra = nullptr) const;
  // Restores runtime state, counters and position; `extra` receives the "run.*" entries.
  Status load_state(const StateDict& in, StateDict* extra = nullptr);
  // Atomic: temp file + fsync + rename + directory fsync (format: checkpoint.h).
  Status save_checkpoint(const std::string& path, const StateDict* extra = nullptr) const;
  Status load_checkpoint(const std::string& path, StateDict* extra = nullptr);

  // Hot swap at the current episode boundary through `swap` (e.g. PluginLoader::hot_swap from
  // one plugin to another); see Runtime::swap_with.
  Result<SwapReport> swap_with(const Runtime::SwapFn& swap);

 private:
  TrainSession() = default;
  // The finiteness check after a tick of graph g (SessionOptions::check_finite).
  Status check_finite_after(int graph, int64_t step) const;
  // Per graph: whether it is an update graph, and the resources its nodes write (index, node).
  struct GraphWrites {
    bool update = false;
    std::vector<std::pair<int, std::string>> resources;
  };
  std::vector<GraphWrites> writes_;
  bool check_finite_ = true;
  std::shared_ptr<const Pipeline> pipeline_;
  std::unique_ptr<Runtime> runtime_;
  int64_t next_ = 0;
  double train_seconds_ = 0;
};

// The pipeline JSON with every "type"/"op" "<from>.x" renamed to "<to>.x" and `from` replaced
// by `to` in "plugins" (what runs after a swap from plugin `from` to `to`). With a registry (that
// holds `to`'s entries), parameters a renamed entry does not declare are dropped.
nlohmann::json rename_plugin(const nlohmann::json& pipeline, const std::string& from,
                             const std::string& to, const Registry* registry = nullptr);

// One line per swapped resource / operator of a plugin swap.
struct SwapLine {
  std::string what;        // "resource 'actor': ippo.actor -> mappo.actor"
  bool kept = false;       // resources: state carried bit for bit (else rebuilt: inputs differ)
  bool stateless = false;  // resources with an empty state
  std::string text() const;
};

// Swaps plugin `from` for `to` in the session's runtime at the current episode boundary
// (PluginLoader::hot_swap through TrainSession::swap_with). Every swapped resource is compared
// before / after: "kept (state carried)" or "rebuilt (inputs differ)".
Result<std::vector<SwapLine>> swap_plugin(TrainSession& session, PluginLoader& loader,
                                          const std::string& from, const std::string& to);

}  // namespace mf::train
