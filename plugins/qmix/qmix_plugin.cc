// The QMIX plugin: graph wrappers of operators/qmix and the episode replay of operators/rl, on the
// plugin kit. Resources:
//   qmix.learner  agent Q network + monotonic mixer, their targets and the optimiser (a kit
//                 network resource: env dependency, lr schedule, state key gradient_steps)
//   qmix.replay   episode-major replay (operators/rl/replay_buffer.h), saved in checkpoints
// Operators:
//   qmix.act      obs -> actions: epsilon-greedy, epsilon a linear schedule of env steps; greedy
//                 for evaluation. Shardable.
//   qmix.store    obs, actions, reward, done, truncated -> stored: step t into the replay
//   qmix.update   obs (post-episode) -> stats: completes the episodes, then `updates` gradient
//                 steps on batches drawn with (seed, "qmix.replay", episode, update), the batch
//                 split over fixed row blocks that run on every executor thread
#include <array>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "base/counter_rng.h"
#include "graph/contract_builder.h"
#include "graph/plugin_api.h"
#include "operators/qmix/qmix.h"
#include "operators/rl/replay_buffer.h"
#include "plugins/kit/kit.h"

namespace mf::qmix_plugin {

namespace {

using qmix::BatchView;
using qmix::EpsilonSchedule;
using qmix::Optimiser;
using qmix::Qmix;
using qmix::QmixConfig;
using qmix::TeamReward;
using qmix::TrainStats;

constexpr const char* kLearnerType = "qmix.learner";
constexpr const char* kReplayType = "qmix.replay";

class LearnerResource : public kit::NetworkResource {
 public:
  Qmix& qmix() { return *qmix_; }
  const Qmix& qmix() const { return *qmix_; }

  static ResourceContract contract() {
    ResourceContract rc = NetworkResource::contract(
        kLearnerType,
        "QMIX: shared-parameter agent Q network (own observation + one-hot agent id), monotonic "
        "mixing network with hypernetworks on the global state (absolute-valued mixing "
        "weights, state-dependent bias and V(s)), target copies of both, one optimiser over "
        "all parameters. Init from (seed + seed_offset).",
        "agent and mixer",
        params_of(
            choice_param("agent", "mlp", {"mlp", "gru", "entity"},
                         "agent network: mlp (layers x hidden ReLU) or gru (PyMARL's RNN agent: "
                         "Linear(hidden) + ReLU, a GRU cell of hidden units carried from step to "
                         "step and zeroed at episode start, Linear(actions); layers unused); gru "
                         "trains on whole episodes (qmix.update sample = episodes); entity: the "
                         "mlp reading an entity encoder's mean-pooled latent of the observation "
                         "and the id instead of [obs, id] (GACRL's encoder without its VAE "
                         "head; docs/learning.md section 11)"),
            kit::kEntityHidden, kit::kEntityLayers, kit::kEntityLatent,
            int_param("block_episodes", 4,
                      "gru: episodes per gradient block (fixes the summation order)")
                .range(1, 1 << 20),
            int_param("embed", 32, "mixing hidden width").range(1, 4096),
            int_param("hypernet_hidden", 64, "hidden width of the weight hypernetworks")
                .range(1, 4096),
            int_param("hypernet_layers", 2, "1 = linear hypernetworks, 2 = one ReLU hidden layer")
                .range(1, 2),
            float_param("gamma", 0.99, "discount").range(0.0, 1.0),
            bool_param("double_q", true,
                       "double-Q targets: the online agent picks the next action, the target "
                       "agent values it"),
            choice_param("team_reward", "sum", {"sum", "mean"},
                         "the team reward learned from: sum (EPyMARL's common reward) or mean "
                         "over agents of the stepped per-agent rewards"),
            choice_param("optimiser", "adam", {"adam", "rmsprop"},
                         "Adam (PyTorch defaults) or RMSprop (alpha 0.99, eps 1e-5, PyMARL's)"),
            int_param("target_update_every", 200,
                      "hard target copy every this many gradient steps (when tau = 0)")
                .range(1, 1e12),
            float_param("tau", 0.0, "Polyak rate after every gradient step (0 = hard copies)")
                .range(0.0, 1.0),
            int_param("block_rows", 16,
                      "transitions per gradient block: fixes the summation order, so any thread "
                      "count gives the same numbers")
                .range(1, 1 << 20)));
    rc.memory = kit::network_memory(
        [](const ResourceContext& ctx, const EnvShape& env) -> Result<MemoryPart> {
          auto c = config(ctx, env);
          if (!c.ok()) return c.status();
          const QmixConfig& q = c.value();
          const nn::NetworkBytes b = Qmix::bytes_for(q);
          return MemoryPart{b.held,
                            std::string("agent and mixer networks with their target copies (") +
                                (q.recurrent  ? "gru"
                                 : q.entities ? "entity"
                                              : "mlp") +
                                " agent, hidden " + std::to_string(q.hidden) + ", embed " +
                                std::to_string(q.embed) + ", hypernet_hidden " +
                                std::to_string(q.hypernet_hidden) + ")",
                            /*on_first_write=*/false, b.saved};
        });
    return rc;
  }

  // The learner's config from its resolved parameters (open_network and the memory estimate).
  static Result<QmixConfig> config(const ResourceContext& ctx, const EnvShape& env) {
    MF_RETURN_IF_ERROR(kit::require_discrete_actions(ctx, env));
    QmixConfig c;
    c.agents = env.agents;
    c.obs_dim = env.obs_width;
    c.actions = env.action.actions;
    c.hidden = static_cast<int>(ctx.param_int("hidden"));
    c.layers = static_cast<int>(ctx.param_int("layers"));
    c.recurrent = ctx.param_string("agent") == "gru";
    if (ctx.param_string("agent") == "entity") {
      auto trunk = kit::entity_trunk(ctx, env);
      if (!trunk.ok()) return trunk.status();
      c.entities = trunk.value();
    }
    c.block_episodes = static_cast<int>(ctx.param_int("block_episodes"));
    c.embed = static_cast<int>(ctx.param_int("embed"));
    c.hypernet_hidden = static_cast<int>(ctx.param_int("hypernet_hidden"));
    c.hypernet_layers = static_cast<int>(ctx.param_int("hypernet_layers"));
    c.gamma = ctx.param_double("gamma");
    c.double_q = ctx.param_bool("double_q");
    c.team_reward =
        ctx.param_string("team_reward") == "mean" ? TeamReward::kMean : TeamReward::kSum;
    c.optimiser =
        ctx.param_string("optimiser") == "rmsprop" ? Optimiser::kRmsprop : Optimiser::kAdam;
    c.lr = ctx.param_double("lr");
    c.max_grad_norm = ctx.param_double("max_grad_norm");
    c.target_update_every = ctx.param_int("target_update_every");
    c.tau = ctx.param_double("tau");
    c.block_rows = static_cast<int>(ctx.param_int("block_rows"));
    if (std::string e = c.check(); !e.empty()) return Status::error(ctx.name + ": " + e);
    return c;
  }

 protected:
  Status open_network(const ResourceContext& ctx) override {
    auto c = config(ctx, env());
    if (!c.ok()) return c.status();
    qmix_ = std::make_unique<Qmix>(c.value(), init_seed());
    return Status();
  }
  void save_network(StateDict& out) const override { qmix_->save_state(out); }
  Status load_network(const StateDict& in) override { return qmix_->load_state(in); }

 private:
  std::unique_ptr<Qmix> qmix_;
};

class ReplayResource : public Resource {
 public:
  static ResourceContract contract() {
    ResourceContract rc;
    rc.type_key = kReplayType;
    rc.doc =
        "Episode-major replay: one slot per env episode (T+1 observations, T actions, rewards, "
        "termination flags; next observations and the global state derived, not stored). "
        "Allocated at the first stored step; the committed episodes are saved in checkpoints.";
    rc.params = params_of(
        kit::env_param(),
        int_param("capacity", 10000, "replay size, in capacity_unit").range(1, 1e9),
        choice_param("capacity_unit", "transitions", {"transitions", "episodes"},
                     "transitions: capacity / episode_length whole episodes are kept (10,000 "
                     "transitions of 75 steps = 133 episodes); episodes: capacity episodes"));
    rc.dependencies = {kit::env_dependency()};
    rc.memory = [](const ResourceSizing& sizing) -> std::vector<MemoryPart> {
      if (sizing.env == nullptr) return {};
      const rl::ReplayConfig c =
          config(*sizing.env, sizing.params->value("capacity", int64_t{0}),
                 sizing.params->value("capacity_unit", std::string("transitions")));
      if (!c.check().empty()) return {};  // open() reports it
      return {{rl::ReplayBuffer::bytes_for(c),
               "replay (" + std::to_string(c.capacity) + " episodes, T = " +
                   std::to_string(c.episode_length) + ", N = " + std::to_string(c.agents) +
                   ", obs width " + std::to_string(c.obs_dim) + ")",
               /*on_first_write=*/true,  // an evaluation, which only acts, never allocates it
               /*saved=*/rl::ReplayBuffer::bytes_for(c)}};  // once full, a checkpoint has it all
    };
    return rc;
  }

  // The buffer's shape from the env's and the capacity parameters (open and the memory estimate).
  static rl::ReplayConfig config(const EnvShape& s, int64_t cap, const std::string& unit) {
    rl::ReplayConfig c;
    c.episode_length = s.episode_length;
    c.envs = s.envs;
    c.agents = s.agents;
    c.obs_dim = s.obs_width;
    c.actions = s.action.kind == ActionKind::kDiscrete ? s.action.actions : 0;
    c.capacity = static_cast<int>(unit == "episodes" ? cap : cap / s.episode_length);
    return c;
  }

  Status open(const ResourceContext& ctx) override {
    auto shape = kit::env_shape(ctx);
    if (!shape.ok()) return shape.status();
    const EnvShape& s = shape.value();
    const int64_t cap = ctx.param_int("capacity");
    const rl::ReplayConfig c = config(s, cap, ctx.param_string("capacity_unit"));
    if (std::string e = c.check(); !e.empty())
      return Status::error(ctx.name + ": " + e + " (parameter capacity = " + std::to_string(cap) +
                           " " + ctx.param_string("capacity_unit") + ", episodes of " +
                           std::to_string(s.episode_length) + " steps)");
    replay_.emplace(c);
    return Status();
  }
  Status save_state(StateDict& out) const override {
    replay_->save(out, "replay");
    return Status();
  }
  Status load_state(const StateDict& in) override { return replay_->load(in, "replay"); }
  rl::ReplayBuffer& replay() { return *replay_; }

 private:
  std::optional<rl::ReplayBuffer> replay_;
};

// ---- operators ------------------------------------------------------------------------------

constexpr In kObs = In::f32(0, "obs", "E, N, 6*N", "observations (env.observe obs)");

// A library error (replay, learner) as the node's error.
Status node_status(const ProcessContext& ctx, Status s) {
  return s.ok() ? s : Status::error(ctx.node_id() + ": " + s.message());
}
constexpr Uses kReadLearner{"learner", kLearnerType, Access::kRead, "the agent Q network"};

class ActOp : public Operator {
 public:
  static constexpr Out kActions = Out::i32(0, "actions", "E, N", "discrete actions");
  static constexpr Param<bool> kGreedy =
      bool_param("greedy", false, "argmax Q (epsilon 0), for evaluation");
  static constexpr Param<double> kEpsStart =
      float_param("epsilon_start", 1.0, "epsilon at env step 0").range(0.0, 1.0);
  static constexpr Param<double> kEpsFinish =
      float_param("epsilon_finish", 0.05, "epsilon after epsilon_anneal_steps").range(0.0, 1.0);
  static constexpr Param<int64_t> kEpsSteps =
      int_param("epsilon_anneal_steps", 50000,
                "env steps (all envs) of the linear epsilon decay; env steps so far = "
                "(episode * episode_length + step) * envs")
          .range(1, 1e15);

  Status open(OpenContext& ctx) override {
    MF_RETURN_IF_ERROR(kit::require_resource(ctx, "learner", res_));
    MF_RETURN_IF_ERROR(kit::bind_agents(ctx, res_->env(), kObs, &E_, &N_));
    greedy_ = ctx.param(kGreedy);
    epsilon_ = EpsilonSchedule{ctx.param(kEpsStart), ctx.param(kEpsFinish), ctx.param(kEpsSteps)};
    const Qmix& q = res_->qmix();
    in_.assign(static_cast<size_t>(E_) * N_ * q.config().input_dim(), 0.0f);
    if (q.config().recurrent)
      hidden_.assign(static_cast<size_t>(E_) * N_ * q.config().hidden, 0.0f);
    float* h = hidden_.empty() ? nullptr : hidden_.data();
    ws_.open(E_, ctx.block_rows(), [&](qmix::ActWorkspace& ws, int64_t rows) {
      (void)q.q_values(in_.data(), static_cast<int>(rows) * N_, ws, h, h);
    });
    std::fill(hidden_.begin(), hidden_.end(), 0.0f);
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    auto ws = ws_.of(ctx);
    if (!ws.ok()) return ws.status();
    const int rb = static_cast<int>(ctx.rows().begin) * N_,
              re = static_cast<int>(ctx.rows().end) * N_;
    const Qmix& q = res_->qmix();
    const int w = q.config().input_dim();
    q.build_inputs(ctx.in(kObs).f32() + static_cast<int64_t>(rb) * q.config().obs_dim, re - rb,
                   in_.data() + static_cast<int64_t>(rb) * w);
    const TickInfo& t = ctx.tick();
    const int64_t env_steps =
        (t.episode * res_->env().episode_length + t.step) * static_cast<int64_t>(E_);
    const double eps = greedy_ ? 0.0 : epsilon_.at(env_steps);
    const auto key =
        rng::StreamKey::make(t.seed, rng::stream_id("qmix.act"), static_cast<uint64_t>(t.episode),
                             static_cast<uint64_t>(t.step));
    float* h = nullptr;
    if (!hidden_.empty()) {  // the recurrent state, zeroed at the episode's first step
      h = hidden_.data();
      const int H = q.config().hidden;
      if (t.step == 0)
        std::fill(h + static_cast<int64_t>(rb) * H, h + static_cast<int64_t>(re) * H, 0.0f);
    }
    q.act_rows(rb, re, in_.data(), eps, key, ctx.out(kActions).i32(), *ws.value(), h);
    return Status();
  }

 private:
  LearnerResource* res_ = nullptr;
  int E_ = 0, N_ = 0;
  bool greedy_ = false;
  EpsilonSchedule epsilon_;
  std::vector<float> in_;
  std::vector<float> hidden_;  // [E*N, hidden], gru agents only
  kit::BlockWorkspaces<qmix::ActWorkspace> ws_;
};

class StoreOp : public Operator {
 public:
  static constexpr In kObsTaken =
      In::f32(0, "obs", "E, N, 6*N", "observations the actions were taken on");
  static constexpr In kActionsTaken = In::i32(1, "actions", "E, N", "actions taken");
  static constexpr In kReward = In::f32(2, "reward", "E, N", "reward to learn from (per agent)");
  static constexpr In kDone = In::i32(3, "done", "E", "1 where the episode ended");
  static constexpr In kTruncated = In::i32(
      4, "truncated", "E", "1 where it ended by the time limit (then the target bootstraps)");
  static constexpr Out kStored = Out::i32(0, "stored", "1", "committed episodes in the replay");
  static constexpr Param<bool> kBootstrapTruncated =
      bool_param("bootstrap_truncated", true,
                 "true: a time-limit truncation bootstraps from the next observation (the "
                 "textbook treatment); false: the time limit ends the return like a "
                 "termination (finite-horizon values, as JaxMARL's QMIX; see docs/learning.md)");
  static constexpr Param<bool> kRecord =
      bool_param("record", true, "false: store nothing (evaluation; the replay stays unallocated)");

  Status open(OpenContext& ctx) override {
    MF_RETURN_IF_ERROR(kit::require_resource(ctx, "replay", res_));
    const rl::ReplayConfig& c = res_->replay().config();
    E_ = static_cast<int>(ctx.symbol("E"));
    N_ = static_cast<int>(ctx.symbol("N"));
    if (E_ != c.envs || N_ != c.agents)
      return Status::error(ctx.node_id() + ": inputs have E = " + std::to_string(E_) +
                           ", N = " + std::to_string(N_) + "; the replay's env has E = " +
                           std::to_string(c.envs) + ", N = " + std::to_string(c.agents));
    record_ = ctx.param(kRecord);
    bootstrap_truncated_ = ctx.param(kBootstrapTruncated);
    if (std::string e = c.check_writable(); record_ && !e.empty())
      return Status::error(ctx.node_id() + ": replay: " + e);
    terminated_.assign(static_cast<size_t>(E_), 0);
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    rl::ReplayBuffer& r = res_->replay();
    const int t = static_cast<int>(ctx.tick().step);
    if (record_) {
      if (t == 0) {
        if (r.writing()) r.abandon_open();
        MF_RETURN_IF_ERROR(node_status(ctx, r.begin_episodes()));
      }
      const int32_t* done = ctx.in(kDone).i32();
      const int32_t* trunc = ctx.in(kTruncated).i32();
      for (int e = 0; e < E_; ++e)
        terminated_[static_cast<size_t>(e)] =
            done[e] != 0 && (trunc[e] == 0 || !bootstrap_truncated_);
      MF_RETURN_IF_ERROR(
          node_status(ctx, r.write_step(t, ctx.in(kObsTaken).f32(), ctx.in(kActionsTaken).i32(),
                                        ctx.in(kReward).f32(), terminated_.data())));
    }
    ctx.out(kStored).i32()[0] = static_cast<int32_t>(std::min<int64_t>(r.size(), INT32_MAX));
    return Status();
  }

 private:
  ReplayResource* res_ = nullptr;
  int E_ = 0, N_ = 0;
  bool record_ = true, bootstrap_truncated_ = true;
  std::vector<int32_t> terminated_;
};

class UpdateOp : public Operator {
 public:
  static constexpr In kFinalObs =
      In::f32(0, "obs", "E, N, 6*N", "the post-episode observation (the last next observation)");
  static constexpr Out kStats = Out::metrics(0, "stats", "update statistics (means over updates)");
  static constexpr Param<int64_t> kBatch =
      int_param("batch", 64, "transitions (sample = transitions) or episodes per gradient step")
          .range(1, 1 << 20);
  static constexpr Param<std::string> kSample =
      choice_param("sample", "transitions", {"transitions", "episodes"},
                   "draw single transitions, or whole episodes (all their steps train)");
  static constexpr Param<int64_t> kUpdates =
      int_param("updates", 1, "gradient steps after each schedule episode").range(0, 1 << 20);
  static constexpr Param<int64_t> kWarmup =
      int_param("warmup", 0,
                "committed transitions needed before the first gradient step (0 = one batch)")
          .range(0, 1e12);

  Status open(OpenContext& ctx) override {
    MF_RETURN_IF_ERROR(kit::require_resource(ctx, "learner", learner_));
    MF_RETURN_IF_ERROR(kit::require_resource(ctx, "replay", replay_));
    int E = 0, N = 0;
    MF_RETURN_IF_ERROR(kit::bind_agents(ctx, learner_->env(), kFinalObs, &E, &N));
    const rl::ReplayConfig& c = replay_->replay().config();
    if (c.obs_dim != learner_->qmix().config().obs_dim || c.agents != N)
      return Status::error(ctx.node_id() + ": the replay and the learner see different envs");
    batch_ = static_cast<int>(ctx.param(kBatch));
    episodes_ = ctx.param(kSample) == "episodes";
    if (learner_->qmix().config().recurrent && !episodes_)
      return Status::error(ctx.node_id() +
                           ": parameter sample is 'transitions', but the learner's "
                           "agent is a gru, which trains on whole episodes: set sample to "
                           "'episodes'");
    updates_ = ctx.param(kUpdates);
    const int64_t per_draw = episodes_ ? c.episode_length : 1;
    warmup_ = ctx.param(kWarmup) > 0 ? ctx.param(kWarmup) : batch_ * per_draw;
    if (episodes_)
      episode_batch_.emplace(c, batch_);
    else
      transition_batch_.emplace(c, batch_);
    MetricRecord& m = ctx.out_metrics(kStats);
    m.clear();
    for (const char* name : kMetrics) m.add(name);
    return Status();
  }

  Status process(ProcessContext& ctx) override {
    rl::ReplayBuffer& r = replay_->replay();
    if (r.writing()) {
      MF_RETURN_IF_ERROR(node_status(ctx, r.write_final(ctx.in(kFinalObs).f32())));
      MF_RETURN_IF_ERROR(node_status(ctx, r.commit()));
    }
    Qmix& q = learner_->qmix();
    // Means over the updates of the first four values; the fifth is the replay's size.
    std::array<double, kMetrics.size() - 1> sum{};
    int64_t done = 0;
    if (r.transitions() >= warmup_) {
      q.set_lr(learner_->lr_at(ctx.tick().episode));
      for (int64_t u = 0; u < updates_; ++u) {
        const auto key = rng::StreamKey::make(ctx.tick().seed, rng::stream_id("qmix.replay"),
                                              static_cast<uint64_t>(ctx.tick().episode),
                                              static_cast<uint64_t>(u));
        q.begin_batch(sample(r, key));
        kit::for_each_block(q.blocks(), [&q](int k) { q.compute_block(k); });
        const TrainStats s = q.apply();
        const std::array<double, kMetrics.size() - 1> v = {s.loss, s.q_taken, s.target,
                                                           s.grad_norm};
        for (size_t k = 0; k < v.size(); ++k) sum[k] += v[k];
        ++done;
      }
      learner_->count_gradient_steps(done);
    }
    MetricRecord& m = ctx.out_metrics(kStats);
    for (size_t k = 0; k < sum.size(); ++k)
      m.set(static_cast<int>(k), done > 0 ? sum[k] / static_cast<double>(done) : 0.0);
    m.set(static_cast<int>(sum.size()), static_cast<double>(r.transitions()));
    return Status();
  }

 private:
  static constexpr std::array kMetrics = {"td_loss", "q_taken", "td_target", "grad_norm",
                                          "replay_transitions"};
  BatchView sample(const rl::ReplayBuffer& r, rng::StreamKey key) {
    BatchView v;
    const int N = r.config().agents, d = r.config().obs_dim;
    if (episodes_) {
      rl::EpisodeBatch& b = *episode_batch_;
      r.sample_episodes(key, batch_, b);
      // Time-major: transition (t, b) is row t * B + b; its next observation is B rows on.
      v.rows = b.rows * r.config().episode_length;
      v.steps = r.config().episode_length;
      v.episodes = b.rows;
      v.obs = b.obs.data();
      v.next_obs = b.obs.data() + static_cast<int64_t>(b.rows) * N * d;
      v.actions = b.actions.data();
      v.rewards = b.rewards.data();
      v.terminated = b.terminated.data();
    } else {
      rl::TransitionBatch& b = *transition_batch_;
      r.sample_transitions(key, batch_, b);
      v.rows = b.rows;
      v.obs = b.obs.data();
      v.next_obs = b.next_obs.data();
      v.actions = b.actions.data();
      v.rewards = b.rewards.data();
      v.terminated = b.terminated.data();
    }
    return v;
  }

  LearnerResource* learner_ = nullptr;
  ReplayResource* replay_ = nullptr;
  int batch_ = 64;
  bool episodes_ = false;
  int64_t updates_ = 1, warmup_ = 0;
  std::optional<rl::TransitionBatch> transition_batch_;
  std::optional<rl::EpisodeBatch> episode_batch_;
};

Status register_qmix(Registry& reg, const PluginOwner* owner) {
  MF_RETURN_IF_ERROR(
      reg.add_resource(LearnerResource::contract(), kit::factory_of<LearnerResource>(), owner));
  MF_RETURN_IF_ERROR(
      reg.add_resource(ReplayResource::contract(), resource_factory_of<ReplayResource>(), owner));
  MF_RETURN_IF_ERROR(reg.add_operator(
      ContractBuilder("qmix.act",
                      "Epsilon-greedy actions of the agent Q network: explore where "
                      "StreamKey(seed, \"qmix.act\", episode, step).uniform(env, agent, 0) < "
                      "epsilon (then a uniform action from draw 1), else argmax Q. Shardable.")
          .inputs({kObs})
          .outputs({ActOp::kActions})
          .params(ActOp::kGreedy, ActOp::kEpsStart, ActOp::kEpsFinish, ActOp::kEpsSteps)
          .uses(kReadLearner)
          .shardable(),
      operator_factory_of<ActOp>(), owner));
  MF_RETURN_IF_ERROR(reg.add_operator(
      ContractBuilder("qmix.store",
                      "Writes step t of every env's episode into the replay (step 0 claims the "
                      "next slots); terminated = done and not truncated (or done, with "
                      "bootstrap_truncated false).")
          .inputs({StoreOp::kObsTaken, StoreOp::kActionsTaken, StoreOp::kReward, StoreOp::kDone,
                   StoreOp::kTruncated})
          .outputs({StoreOp::kStored})
          .params(StoreOp::kBootstrapTruncated, StoreOp::kRecord)
          .uses(Uses{"replay", kReplayType, Access::kWrite, "the replay"}),
      operator_factory_of<StoreOp>(), owner));
  return reg.add_operator(
      ContractBuilder("qmix.update",
                      "Completes the episodes with the post-episode observation, then (once the "
                      "replay holds warmup transitions) `updates` QMIX gradient steps: batch "
                      "from (seed, \"qmix.replay\", episode, update), double-Q TD targets from "
                      "the target networks, MSE, gradient clipping, the optimiser; the batch is "
                      "split over fixed blocks of block_rows transitions run on every thread and "
                      "summed in block order.")
          .inputs({UpdateOp::kFinalObs})
          .outputs({UpdateOp::kStats})
          .params(UpdateOp::kBatch, UpdateOp::kSample, UpdateOp::kUpdates, UpdateOp::kWarmup)
          .uses(Uses{"learner", kLearnerType, Access::kWrite, "the networks to train"},
                Uses{"replay", kReplayType, Access::kWrite, "the replay to complete and sample"}),
      operator_factory_of<UpdateOp>(), owner);
}

}  // namespace

}  // namespace mf::qmix_plugin

MF_PLUGIN("qmix", "1.0.0", mf::qmix_plugin::register_qmix)
