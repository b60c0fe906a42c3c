// A plain C++ PPO training loop on simple_spread (no graph): E envs reset together, one episode
// of max_cycles steps in every env per iteration (truncation bootstrapped from the critic), then
// one PPO update (advantages by GAE, actor and critic epochs — concurrently when threads = 2).
// Used by the learning tests and benchmarks, so learning is verified independently of graph/.
//
// Randomness: env resets from (seed, "env.reset", iteration), actions from
// (seed, "ppo.act", iteration, step) per (env, agent), minibatches from (seed, "rl.minibatch",
// update, epoch). Evaluation resets from episode indices >= kEvalEpisodeBase (disjoint from
// training) and acts greedily. Env blocks have a fixed size, so results do not depend on the
// thread count.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "base/state_dict.h"
#include "operators/curriculum/shaping.h"
#include "operators/metrics/episode_metrics.h"
#include "operators/ppo/actor.h"
#include "operators/ppo/critic.h"

namespace mf::ppo {

inline constexpr uint64_t kEvalEpisodeBase = uint64_t{1} << 62;

struct TrainConfig {
  PpoConfig ppo;
  int agents = 3;
  int envs = 64;
  int max_cycles = 25;
  int64_t iterations = 50;  // each: one episode in every env, then one PPO update
  uint64_t seed = 1;
  int threads = 1;           // 1 or 2 (rollout env blocks and actor/critic update in parallel)
  int block_envs = 16;       // env rows per rollout block (independent of threads)
  double local_ratio = 0.5;  // training local_ratio when there is no curriculum
  // Optional curriculum JSON (see operators/curriculum/curriculum.h) with schedules
  // "local_ratio" and, when shaping, "coverage_threshold"; advanced by envs per iteration.
  std::string curriculum;
  bool shaping = false;              // train on shaped rewards (metrics.md)
  double coverage_threshold = 0.15;  // tau when shaping without a curriculum schedule
  curriculum::ShapingParams shaping_params;
  int eval_episodes = 0;  // greedy evaluation episodes after training (0 = none)
  int eval_envs = 100;    // envs of the evaluation batch

  std::string check() const;
};

struct IterationStats {
  int64_t iteration = 0;
  metrics::EpisodeMetrics mean;  // mean over the iteration's E training episodes
  ActorStats actor;
  CriticStats critic;
  double rollout_seconds = 0.0;
  double update_seconds = 0.0;
};

struct TrainResult {
  std::vector<metrics::EpisodeMetrics> episodes;  // every training episode, E per iteration
  std::vector<IterationStats> iterations;
  std::vector<metrics::EpisodeMetrics> eval;  // greedy evaluation after training
  int64_t env_steps = 0;
  int64_t agent_steps = 0;
  int64_t gradient_steps = 0;  // actor minibatch steps (the critic takes as many)
  double seconds = 0.0;        // training wall time (evaluation excluded)
};

// Mean of every metric over a list of episodes.
metrics::EpisodeMetrics mean_metrics(const std::vector<metrics::EpisodeMetrics>& episodes);

class PpoTrainer {
 public:
  explicit PpoTrainer(const TrainConfig& config);  // precondition: config.check() is empty
  ~PpoTrainer();
  PpoTrainer(const PpoTrainer&) = delete;
  PpoTrainer& operator=(const PpoTrainer&) = delete;

  // One rollout (an episode in every env) and one PPO update. Appends episode metrics to
  // `episodes` if given.
  IterationStats iterate(std::vector<metrics::EpisodeMetrics>* episodes = nullptr);
  // Greedy evaluation at local_ratio 0.5 (the reported scale), eval reset streams.
  std::vector<metrics::EpisodeMetrics> evaluate(int episodes) const;

  int64_t iteration() const { return iteration_; }
  PpoActor& actor() { return *actor_; }
  PpoCritic& critic() { return *critic_; }
  const TaskShape& shape() const { return shape_; }

  // "actor/...", "critic/...", integers "train/iteration" and "train/curriculum_episode".
  void save_state(StateDict& dict) const;
  Status load_state(const StateDict& dict);

 private:
  struct Impl;
  TrainConfig config_;
  TaskShape shape_;
  std::unique_ptr<PpoActor> actor_;
  std::unique_ptr<PpoCritic> critic_;
  std::unique_ptr<Impl> impl_;
  int64_t iteration_ = 0;
};

// Trains config.iterations iterations, then evaluates config.eval_episodes greedy episodes.
TrainResult train_ppo(const TrainConfig& config);

}  // namespace mf::ppo
