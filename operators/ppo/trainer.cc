#include "operators/ppo/trainer.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>
#include <tbb/partitioner.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <optional>

#include "operators/curriculum/curriculum.h"
#include "operators/env/simple_spread.h"
#include "operators/ppo/inputs.h"
#include "operators/rl/rollout_buffer.h"

namespace mf::ppo {

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

struct Block {
  nn::Workspace<float> actor_ws, critic_ws;
};

}  // namespace

std::string TrainConfig::check() const {
  std::string e = ppo.check();
  if (!e.empty()) return "ppo: " + e;
  if (agents < 1) return "agents must be >= 1";
  if (envs < 1) return "envs must be >= 1";
  if (max_cycles < 1) return "max_cycles must be >= 1";
  if (iterations < 0) return "iterations must be >= 0";
  if (threads < 1 || threads > 64) return "threads must be in [1, 64]";
  if (block_envs < 1) return "block_envs must be >= 1";
  if (!(local_ratio >= 0 && local_ratio <= 1)) return "local_ratio must be in [0, 1]";
  if (!(coverage_threshold > 0)) return "coverage_threshold must be > 0";
  if (eval_episodes < 0 || eval_envs < 1) return "eval_episodes >= 0, eval_envs >= 1";
  if (!curriculum.empty()) {
    auto parsed = curriculum::Curriculum::from_json_text(curriculum);
    if (!parsed.ok()) return "curriculum: " + parsed.error;
    if (!parsed.value->contains("local_ratio")) return "curriculum: needs a local_ratio schedule";
  }
  return "";
}

metrics::EpisodeMetrics mean_metrics(const std::vector<metrics::EpisodeMetrics>& episodes) {
  metrics::EpisodeMetrics m;
  if (episodes.empty()) return m;
  for (const auto& e : episodes) {
    m.raw_return += e.raw_return;
    m.team_return += e.team_return;
    m.shaped_return += e.shaped_return;
    m.min_landmark_distance += e.min_landmark_distance;
    m.mean_landmark_distance += e.mean_landmark_distance;
    m.landmarks_covered += e.landmarks_covered;
    m.landmarks_covered_tau += e.landmarks_covered_tau;
    m.collision_rate += e.collision_rate;
    m.collisions += e.collisions;
    m.steps += e.steps;
  }
  const double k = static_cast<double>(episodes.size());
  m.raw_return /= k;
  m.team_return /= k;
  m.shaped_return /= k;
  m.min_landmark_distance /= k;
  m.mean_landmark_distance /= k;
  m.landmarks_covered /= k;
  m.landmarks_covered_tau /= k;
  m.collision_rate /= k;
  m.collisions /= k;
  m.steps = static_cast<int64_t>(static_cast<double>(m.steps) / k);
  return m;
}

struct PpoTrainer::Impl {
  Impl(const TrainConfig& c, const TaskShape& s, int actor_dim, int critic_dim)
      : env(env::SpreadConfig{c.agents, c.envs, c.max_cycles, c.local_ratio, false}),
        buffer(rl::RolloutConfig{c.max_cycles, c.envs, c.agents, actor_dim, 0, critic_dim}),
        acc(c.envs, c.agents),
        arena(c.threads),
        obs(static_cast<size_t>(c.envs) * s.agents * s.obs_dim),
        post_critic(static_cast<size_t>(c.envs) * s.agents * critic_dim),
        shaped(static_cast<size_t>(c.envs) * s.agents),
        episode_out(static_cast<size_t>(c.envs)),
        blocks(static_cast<size_t>((c.envs + c.block_envs - 1) / c.block_envs)) {
    if (!c.curriculum.empty()) curr = *curriculum::Curriculum::from_json_text(c.curriculum).value;
  }

  template <class F>
  void for_blocks(int threads, F&& f) {
    const int nb = static_cast<int>(blocks.size());
    if (threads <= 1 || nb <= 1) {
      for (int b = 0; b < nb; ++b) f(b);
      return;
    }
    arena.execute([&] {
      tbb::parallel_for(
          tbb::blocked_range<int>(0, nb, 1),
          [&](const tbb::blocked_range<int>& r) {
            for (int b = r.begin(); b < r.end(); ++b) f(b);
          },
          tbb::simple_partitioner());
    });
  }

  env::SimpleSpread env;
  rl::RolloutBuffer buffer;
  metrics::EpisodeAccumulator acc;
  tbb::task_arena arena;
  std::vector<float> obs, post_critic;
  std::vector<double> shaped;
  std::vector<metrics::EpisodeMetrics> episode_out;
  std::vector<Block> blocks;
  std::optional<curriculum::Curriculum> curr;
};

PpoTrainer::PpoTrainer(const TrainConfig& config) : config_(config) {
  shape_.agents = config.agents;
  shape_.obs_dim = 6 * config.agents;
  shape_.state_dim = 6 * config.agents * config.agents;
  shape_.actions = env::kActions;
  actor_ = std::make_unique<PpoActor>(config.ppo, shape_, config.seed);
  critic_ = std::make_unique<PpoCritic>(config.ppo, shape_, config.seed);
  impl_ = std::make_unique<Impl>(config, shape_, actor_->input_dim(), critic_->input_dim());
}

PpoTrainer::~PpoTrainer() = default;

IterationStats PpoTrainer::iterate(std::vector<metrics::EpisodeMetrics>* episodes) {
  Impl& m = *impl_;
  const TrainConfig& c = config_;
  const int n = shape_.agents, E = c.envs, T = c.max_cycles, B = c.block_envs;
  const uint64_t it = static_cast<uint64_t>(iteration_);
  IterationStats stats;
  stats.iteration = iteration_;

  double tau = c.coverage_threshold;
  if (m.curr) {
    const int64_t ep = iteration_ * E;
    m.env.set_local_ratio(m.curr->value_at("local_ratio", ep));
    if (m.curr->contains("coverage_threshold")) tau = m.curr->value_at("coverage_threshold", ep);
  }

  const auto t0 = std::chrono::steady_clock::now();
  m.env.reset(c.seed, it);
  m.acc.reset();
  m.buffer.clear();
  for (int t = 0; t < T; ++t) {
    const rng::StreamKey key =
        rng::StreamKey::make(c.seed, rng::stream_id("ppo.act"), it, static_cast<uint64_t>(t));
    float* a_in = m.buffer.obs(t);
    float* c_in = m.buffer.critic_input(t);
    int32_t* actions = m.buffer.actions(t);
    float* logp = m.buffer.log_probs(t);
    float* values = m.buffer.values(t);
    float* rewards = m.buffer.rewards(t);
    uint8_t* term = m.buffer.terminated(t);
    uint8_t* trunc = m.buffer.truncated(t);
    float* trunc_values = m.buffer.truncation_values(t);
    m.for_blocks(c.threads, [&](int b) {
      const int eb = b * B, ee = std::min(E, eb + B);
      Block& blk = m.blocks[static_cast<size_t>(b)];
      m.env.observe_rows(eb, ee, m.obs.data());
      build_actor_input_rows(c.ppo, shape_, eb, ee, m.obs.data(), a_in);
      build_critic_input_rows(c.ppo, shape_, eb, ee, m.obs.data(), c_in);
      actor_->act_rows(eb * n, ee * n, a_in, key, false, actions, logp, blk.actor_ws);
      critic_->values_rows(eb * n, ee * n, c_in, values, blk.critic_ws);
      m.env.step_rows(eb, ee, actions);
      const double* r = m.env.rewards();
      const double* nearest = m.env.landmark_nearest_distance();
      const double* shaped = nullptr;
      if (c.shaping) {
        curriculum::shape_rewards_rows(n, eb, ee, nearest, r, tau, c.shaping_params,
                                       m.shaped.data());
        shaped = m.shaped.data();
      }
      const double* src = shaped ? shaped : r;
      for (int k = eb * n; k < ee * n; ++k) rewards[k] = static_cast<float>(src[k]);
      metrics::StepOutputs out{m.env.global_reward(), m.env.local_reward(), m.env.colliding_pairs(),
                               nearest, shaped};
      m.acc.add_step_rows(eb, ee, out);
      bool any_trunc = false;
      for (int e = eb; e < ee; ++e) {
        term[e] = 0;
        trunc[e] = m.env.truncated()[e];
        any_trunc |= trunc[e] != 0;
      }
      if (any_trunc) {
        // V of the post-step observation, for the truncation bootstrap.
        m.env.observe_rows(eb, ee, m.obs.data());
        build_critic_input_rows(c.ppo, shape_, eb, ee, m.obs.data(), m.post_critic.data());
        critic_->values_rows(eb * n, ee * n, m.post_critic.data(), trunc_values, blk.critic_ws);
      } else {
        std::fill(trunc_values + eb * n, trunc_values + ee * n, 0.0f);
      }
    });
    actor_->observe_inputs(a_in, static_cast<int64_t>(E) * n);
    critic_->observe_inputs(c_in, static_cast<int64_t>(E) * n);
    m.buffer.commit_step();
  }
  std::fill(m.buffer.last_values(), m.buffer.last_values() + E * n, 0.0f);
  stats.rollout_seconds = seconds_since(t0);

  const auto t1 = std::chrono::steady_clock::now();
  m.buffer.compute_advantages(static_cast<float>(c.ppo.gamma), static_cast<float>(c.ppo.gae_lambda),
                              critic_->value_norm());
  if (c.ppo.normalize_advantages) m.buffer.normalize_advantages();
  if (c.threads > 1) {
    m.arena.execute([&] {
      tbb::parallel_invoke([&] { stats.actor = actor_->train(m.buffer, c.seed, it); },
                           [&] { stats.critic = critic_->train(m.buffer, c.seed, it); });
    });
  } else {
    stats.actor = actor_->train(m.buffer, c.seed, it);
    stats.critic = critic_->train(m.buffer, c.seed, it);
  }
  actor_->commit_input_stats();
  critic_->commit_input_stats();
  stats.update_seconds = seconds_since(t1);

  m.acc.results_rows(0, E, m.episode_out.data());
  stats.mean = mean_metrics(m.episode_out);
  if (episodes) episodes->insert(episodes->end(), m.episode_out.begin(), m.episode_out.end());
  ++iteration_;
  return stats;
}

std::vector<metrics::EpisodeMetrics> PpoTrainer::evaluate(int episodes) const {
  std::vector<metrics::EpisodeMetrics> out;
  if (episodes <= 0) return out;
  const TrainConfig& c = config_;
  const int n = shape_.agents;
  const int E = std::min(episodes, c.eval_envs);
  env::SimpleSpread env(env::SpreadConfig{n, E, c.max_cycles, 0.5, false});
  metrics::EpisodeAccumulator acc(E, n);
  std::vector<float> obs(static_cast<size_t>(E) * n * shape_.obs_dim);
  std::vector<float> in(static_cast<size_t>(E) * n * actor_->input_dim());
  std::vector<int32_t> actions(static_cast<size_t>(E) * n);
  std::vector<metrics::EpisodeMetrics> res(static_cast<size_t>(E));
  nn::Workspace<float> ws;
  const rng::StreamKey unused{};
  for (int done = 0, batch = 0; done < episodes; done += E, ++batch) {
    env.reset(c.seed, kEvalEpisodeBase + static_cast<uint64_t>(batch));
    acc.reset();
    for (int t = 0; t < c.max_cycles; ++t) {
      env.observe_rows(0, E, obs.data());
      build_actor_input_rows(c.ppo, shape_, 0, E, obs.data(), in.data());
      actor_->act_rows(0, E * n, in.data(), unused, true, actions.data(), nullptr, ws);
      env.step(actions.data());
      acc.add_step(metrics::StepOutputs{env.global_reward(), env.local_reward(),
                                        env.colliding_pairs(), env.landmark_nearest_distance(),
                                        nullptr});
    }
    acc.results_rows(0, E, res.data());
    const int take = std::min(E, episodes - done);
    out.insert(out.end(), res.begin(), res.begin() + take);
  }
  return out;
}

void PpoTrainer::save_state(StateDict& dict) const {
  actor_->save_state(dict, "actor/");
  critic_->save_state(dict, "critic/");
  dict.ints["train/iteration"] = iteration_;
}

Status PpoTrainer::load_state(const StateDict& dict) {
  Status s = actor_->load_state(dict, "actor/");
  if (!s.ok()) return s;
  s = critic_->load_state(dict, "critic/");
  if (!s.ok()) return s;
  int64_t it = 0;
  s = dict.get_int("train/iteration", it);
  if (!s.ok()) return s;
  iteration_ = it;
  return Status();
}

TrainResult train_ppo(const TrainConfig& config) {
  TrainResult r;
  PpoTrainer trainer(config);
  const auto t0 = std::chrono::steady_clock::now();
  for (int64_t i = 0; i < config.iterations; ++i) {
    IterationStats st = trainer.iterate(&r.episodes);
    r.gradient_steps += st.actor.minibatches;
    r.iterations.push_back(st);
  }
  r.seconds = seconds_since(t0);
  r.env_steps = config.iterations * config.envs * config.max_cycles;
  r.agent_steps = r.env_steps * config.agents;
  r.eval = trainer.evaluate(config.eval_episodes);
  return r;
}

}  // namespace mf::ppo
