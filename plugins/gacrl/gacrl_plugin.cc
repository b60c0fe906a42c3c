// The GACRL plugin: graph wrappers of operators/gacrl on the plugin kit, laid out as the design
// card's chain (env step -> encode -> message pass -> act, the critic beside it; update and
// exploration per episode). Resources:
//   gacrl.actor           entity encoder (conv-VAE), Gumbel-Softmax messages over the radius
//                         graph, softmax policy; Adam; the message temperature schedule
//   gacrl.central_critic  central critic pooled over the team; Adam; ValueNorm
//   gacrl.rollout         one episode of observations, actions, log-probs, values, rewards
//   gacrl.exploration     adaptive entropy coefficient (EMA of a coverage / distance figure)
// Operators (step graph): gacrl.encode, gacrl.message_pass, gacrl.act, gacrl.critic (all
// shardable over env blocks), gacrl.store, gacrl.exploration_values; (update graph):
// gacrl.advantages, gacrl.adapt, gacrl.update_actor, gacrl.update_critic.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "base/counter_rng.h"
#include "base/schedule.h"
#include "graph/contract_builder.h"
#include "graph/plugin_api.h"
#include "operators/gacrl/actor_learner.h"
#include "operators/gacrl/adaptive_exploration.h"
#include "operators/gacrl/critic_learner.h"
#include "plugins/kit/kit.h"
#include "plugins/kit/on_policy.h"

namespace mf::gacrl_plugin {

namespace {

using gacrl::EntityLayout;
using kit::RolloutResource;

constexpr const char* kActorType = "gacrl.actor";
constexpr const char* kCriticType = "gacrl.central_critic";
constexpr const char* kRolloutType = "gacrl.rollout";
constexpr const char* kExplorationType = "gacrl.exploration";

// The encoder's local view, a parameter of the actor and of the critic: how many of the nearest
// landmarks / other agents an agent's encoder reads (EntitySegment::nearest; 0: all of them).
constexpr Param<int64_t> kNearestLandmarks =
    int_param("nearest_landmarks", 0,
              "the encoder reads only this many landmarks, the nearest (0: all); with 3 and "
              "nearest_agents 2 a team of 6 or 12 looks locally like the 3 it was trained with")
        .range(0, gacrl::EntitySegment::kMaxNearestOf);
constexpr Param<int64_t> kNearestAgents =
    int_param("nearest_agents", 0,
              "the encoder reads only this many other agents, the nearest (0: all)")
        .range(0, gacrl::EntitySegment::kMaxNearestOf);

// The env's observation row as entities (kit::entity_layout), with ctx's local view.
Result<EntityLayout> layout_of(const ResourceContext& ctx, const EnvShape& env) {
  return kit::entity_layout(ctx.name, env, ctx.param_int(std::string(kNearestLandmarks.name)),
                            ctx.param_int(std::string(kNearestAgents.name)));
}

gacrl::EncoderConfig encoder_of(const ResourceContext& ctx) {
  gacrl::EncoderConfig e;
  e.hidden = static_cast<int>(ctx.param_int("hidden"));
  e.layers = static_cast<int>(ctx.param_int("layers"));
  e.latent = static_cast<int>(ctx.param_int("latent"));
  e.pool_heads = static_cast<int>(ctx.param_int("pool_heads"));
  e.decoder_hidden = e.hidden;
  return e;
}

// ---- resources ------------------------------------------------------------------------------

class ActorResource : public kit::NetworkResource {
 public:
  static ResourceContract contract() {
    ResourceContract rc = NetworkResource::contract(
        kActorType,
        "GACRL actor: entity encoder (kernel-1 convolutions over the observation's 2-D entities, "
        "mean pooling, optionally beside attention pooling, mu / log sigma^2 of the latent; "
        "decoder for the VAE loss), a discrete message per agent (straight-through "
        "Gumbel-Softmax over `symbols`), `rounds` rounds of aggregation of the neighbours' "
        "message embeddings and offsets over the radius graph, softmax policy from [mu, "
        "aggregate]; Adam. hidden / layers size the per-entity stack and the policy head. Init "
        "from (seed + seed_offset).",
        "actor",
        params_of(
            int_param("latent", 16, "latent width (the VAE's z, the policy reads mu)")
                .range(1, 1024),
            int_param("pool_heads", 0,
                      "attention-pooling heads beside the encoder's mean over entities (0: the "
                      "mean alone)")
                .range(0, 8),
            kNearestLandmarks, kNearestAgents,
            int_param("symbols", 8, "message alphabet K").range(2, 256),
            int_param("message_dim", 16, "embedding width of a message (and aggregate state)")
                .range(1, 1024),
            int_param("rounds", 1, "message-passing rounds").range(1, 8),
            choice_param("aggregate", "mean", {"mean", "sum", "attention"},
                         "how an agent combines its neighbours' [embedding, offset] (attention: "
                         "softmax weights of query / key dot products, per round)"),
            float_param("radius", 1.5, "communication radius: an edge where |p_i - p_j| < radius")
                .range(0.0, 1e6),
            bool_param("messages", true,
                       "communicate (false: no edges, so every aggregate is zero; the ablation)"),
            float_param("temperature", 1.0, "Gumbel-Softmax temperature at episode 0")
                .range(1e-3, 100.0),
            float_param("temperature_final", 0.5, "temperature after the anneal")
                .range(1e-3, 100.0),
            int_param("temperature_episodes", 0,
                      "schedule episodes of the linear anneal (0 = constant `temperature`)")
                .range(0, int64_t{1} << 40),
            float_param("clip", 0.2, "surrogate ratio clip").range(0.0, 10.0),
            float_param("vae_coef", 0.1, "weight of the VAE loss in the actor loss (0 = VAE off)")
                .range(0.0, 1e6),
            float_param("beta", 1.0, "KL weight inside the VAE loss").range(0.0, 1e6),
            int_param("epochs", 5, "PPO epochs per update").range(1, 1000),
            int_param("minibatches", 4, "minibatches of (step, env) units per epoch")
                .range(1, 4096)));
    rc.memory = kit::network_memory(
        [](const ResourceContext& ctx, const EnvShape& env) -> Result<MemoryPart> {
          auto c = config(ctx, env);
          if (!c.ok()) return c.status();
          const gacrl::PolicyConfig& p = c.value().policy;
          const nn::NetworkBytes b = gacrl::ActorLearner::bytes_for(c.value());
          return MemoryPart{b.held,
                            "actor network (hidden " + std::to_string(p.hidden) + " x " +
                                std::to_string(p.encoder.layers) + " layers, latent " +
                                std::to_string(p.encoder.latent) + ", message_dim " +
                                std::to_string(p.message_dim) + ")",
                            /*on_first_write=*/false, b.saved};
        });
    return rc;
  }
  gacrl::ActorLearner& learner() { return *learner_; }
  const gacrl::ActorLearner& learner() const { return *learner_; }
  double temperature_at(int64_t episode) const { return temperature_.value_at(episode); }
  int position_offset() const { return learner_->config().position_offset; }

  // The learner's config from its resolved parameters (open_network and the memory estimate).
  static Result<gacrl::ActorConfig> config(const ResourceContext& ctx, const EnvShape& env) {
    MF_RETURN_IF_ERROR(kit::require_discrete_actions(ctx, env));
    auto layout = layout_of(ctx, env);
    if (!layout.ok()) return layout.status();
    const ObsSegment* pos = env.find_segment(ObsSegmentKind::kOwnPosition);
    if (pos == nullptr)
      return Status::error(ctx.name +
                           ": the env's observation has no own-position segment, "
                           "which the radius graph is built from");
    gacrl::ActorConfig c;
    c.layout = layout.value();
    c.position_offset = pos->offset;
    c.policy.encoder = encoder_of(ctx);
    c.policy.symbols = static_cast<int>(ctx.param_int("symbols"));
    c.policy.message_dim = static_cast<int>(ctx.param_int("message_dim"));
    c.policy.rounds = static_cast<int>(ctx.param_int("rounds"));
    const std::string agg = ctx.param_string("aggregate");
    c.policy.aggregate = agg == "sum"         ? gacrl::Aggregate::kSum
                         : agg == "attention" ? gacrl::Aggregate::kAttention
                                              : gacrl::Aggregate::kMean;
    c.policy.hidden = c.policy.encoder.hidden;
    c.policy.actions = env.action.actions;
    c.radius = ctx.param_bool("messages") ? static_cast<float>(ctx.param_double("radius")) : 0.0f;
    c.lr = ctx.param_double("lr");
    c.clip = ctx.param_double("clip");
    c.vae_coef = ctx.param_double("vae_coef");
    c.beta = ctx.param_double("beta");
    c.max_grad_norm = ctx.param_double("max_grad_norm");
    c.epochs = static_cast<int>(ctx.param_int("epochs"));
    c.minibatches = static_cast<int>(ctx.param_int("minibatches"));
    return c;
  }

 protected:
  Status open_network(const ResourceContext& ctx) override {
    auto c = config(ctx, env());
    if (!c.ok()) return c.status();
    const int64_t te = ctx.param_int("temperature_episodes");
    temperature_ = te > 0 ? Schedule::linear(ctx.param_double("temperature"),
                                             ctx.param_double("temperature_final"), te)
                          : Schedule::constant(ctx.param_double("temperature"));
    learner_ = std::make_unique<gacrl::ActorLearner>(c.value(), init_seed());
    return Status();
  }
  void save_network(StateDict& out) const override { learner_->save_state(out); }
  Status load_network(const StateDict& in) override { return learner_->load_state(in); }

 private:
  std::unique_ptr<gacrl::ActorLearner> learner_;
  Schedule temperature_ = Schedule::constant(1.0);
};

class CriticResource : public kit::NetworkResource, public kit::ValueNormSource {
 public:
  static ResourceContract contract() {
    ResourceContract rc = NetworkResource::contract(
        kCriticType,
        "GACRL central critic: each agent's observation through its own entity encoder (mu), a "
        "per-agent embedding, the mean over the env's agents (permutation-invariant, any N), "
        "V_i = MLP([team, own]); Adam, Huber loss, ValueNorm. Init from (seed + seed_offset).",
        "critic",
        params_of(
            int_param("latent", 16, "latent width of the critic's encoder").range(1, 1024),
            int_param("pool_heads", 0,
                      "attention-pooling heads beside the critic's encoder's mean over entities "
                      "(0: the mean alone)")
                .range(0, 8),
            kNearestLandmarks, kNearestAgents,
            int_param("embed", 64, "per-agent embedding pooled over the team").range(1, 4096),
            float_param("huber_delta", 10.0, "Huber delta (0 = MSE)").range(0.0, 1e9),
            bool_param("value_norm", false,
                       "ValueNorm on the value targets (off by default: with it the smoke runs "
                       "collapse on 2 of 3 seeds, docs/learning.md)"),
            int_param("epochs", 5, "value epochs per update").range(1, 1000),
            int_param("minibatches", 4, "minibatches of (step, env) units per epoch")
                .range(1, 4096)),
        {std::string(kit::ValueNormSource::kInterfaceId)});
    rc.memory = kit::network_memory(
        [](const ResourceContext& ctx, const EnvShape& env) -> Result<MemoryPart> {
          auto c = config(ctx, env);
          if (!c.ok()) return c.status();
          const gacrl::CriticConfig& v = c.value().critic;
          const nn::NetworkBytes b = gacrl::CriticLearner::bytes_for(c.value());
          return MemoryPart{b.held,
                            "critic network (hidden " + std::to_string(v.hidden) + " x " +
                                std::to_string(v.encoder.layers) + " layers, embed " +
                                std::to_string(v.embed) + ")",
                            /*on_first_write=*/false, b.saved};
        });
    return rc;
  }
  gacrl::CriticLearner& learner() { return *learner_; }
  const gacrl::CriticLearner& learner() const { return *learner_; }
  const rl::RunningNorm* value_norm() const override { return learner_->value_norm(); }
  const void* find_interface(std::string_view id) const override {
    if (id == kit::ValueNormSource::kInterfaceId) return static_cast<const ValueNormSource*>(this);
    return NetworkResource::find_interface(id);
  }

  static Result<gacrl::CriticLearnerConfig> config(const ResourceContext& ctx,
                                                   const EnvShape& env) {
    auto layout = layout_of(ctx, env);
    if (!layout.ok()) return layout.status();
    gacrl::CriticLearnerConfig c;
    c.layout = layout.value();
    c.critic.encoder = encoder_of(ctx);
    c.critic.embed = static_cast<int>(ctx.param_int("embed"));
    c.critic.hidden = c.critic.encoder.hidden;
    c.lr = ctx.param_double("lr");
    c.huber_delta = ctx.param_double("huber_delta");
    c.value_norm = ctx.param_bool("value_norm");
    c.max_grad_norm = ctx.param_double("max_grad_norm");
    c.epochs = static_cast<int>(ctx.param_int("epochs"));
    c.minibatches = static_cast<int>(ctx.param_int("minibatches"));
    return c;
  }

 protected:
  Status open_network(const ResourceContext& ctx) override {
    auto c = config(ctx, env());
    if (!c.ok()) return c.status();
    learner_ = std::make_unique<gacrl::CriticLearner>(c.value(), init_seed());
    return Status();
  }
  void save_network(StateDict& out) const override { learner_->save_state(out); }
  Status load_network(const StateDict& in) override { return learner_->load_state(in); }

 private:
  std::unique_ptr<gacrl::CriticLearner> learner_;
};

// The adaptive entropy coefficient and how the performance figure is read from the env's
// observation at the end of an episode.
class ExplorationResource : public Resource {
 public:
  static ResourceContract contract() {
    ResourceContract rc;
    rc.type_key = kExplorationType;
    rc.doc =
        "GACRL's adaptive exploration: the entropy coefficient follows an exponential moving "
        "average of a per-episode performance figure (distance: minus the mean over envs and "
        "landmarks of the nearest agent's distance at the episode's end; covered_tau: the "
        "fraction of landmarks with an agent within tau) -- decayed while that fast average "
        "leads a slow baseline average by more than `tolerance` (improving), raised when it "
        "does not (a stall or a fall), within [low, high]. Checkpointed.";
    rc.params = params_of(
        kit::env_param(),
        bool_param("adaptive", true, "adapt (false: the coefficient stays `initial`; ablation)"),
        float_param("initial", 0.01, "coefficient at the start").range(0.0, 100.0),
        float_param("low", 0.001, "lower bound").range(1e-9, 100.0),
        float_param("high", 0.03, "upper bound").range(1e-9, 100.0),
        float_param("smoothing", 0.2, "fast EMA weight of the newest figure").range(1e-6, 1.0),
        float_param("baseline_smoothing", 0.02, "slow (baseline) EMA weight, <= smoothing")
            .range(1e-6, 1.0),
        float_param("raise", 1.1, "factor when the average stalls or falls").range(1.0, 100.0),
        float_param("decay", 0.95, "factor when it improves").range(1e-6, 1.0),
        float_param("tolerance", 1e-3, "improvement that counts, in the figure's units")
            .range(0.0, 1e6),
        choice_param("performance", "distance", {"distance", "covered_tau"},
                     "the figure (coverage within 0.1 or 0.15 is near zero early; distance "
                     "moves from the first episodes)"),
        float_param("tau", 0.15, "radius of covered_tau").range(0.0, 1e6));
    rc.dependencies = {kit::env_dependency()};
    return rc;
  }
  Status open(const ResourceContext& ctx) override {
    auto env = kit::env_shape(ctx);
    if (!env.ok()) return env.status();
    const ObsSegment* lm = env.value().find_segment(ObsSegmentKind::kLandmarkOffset);
    if (lm == nullptr || lm->width != 2)
      return Status::error(ctx.name + ": the env's observation has no 2-D landmark offsets");
    landmark_offset_ = lm->offset;
    landmarks_ = lm->count;
    obs_width_ = env.value().obs_width;
    adaptive_ = ctx.param_bool("adaptive");
    covered_ = ctx.param_string("performance") == "covered_tau";
    tau_ = ctx.param_double("tau");
    gacrl::AdaptiveExplorationConfig c;
    c.initial = ctx.param_double("initial");
    c.low = ctx.param_double("low");
    c.high = ctx.param_double("high");
    c.smoothing = ctx.param_double("smoothing");
    c.baseline_smoothing = ctx.param_double("baseline_smoothing");
    c.raise = ctx.param_double("raise");
    c.decay = ctx.param_double("decay");
    c.tolerance = ctx.param_double("tolerance");
    if (std::string e = c.check(); !e.empty()) return Status::error(ctx.name + ": " + e);
    state_.emplace(c);
    return Status();
  }
  Status save_state(StateDict& out) const override {
    state_->save(out, "exploration");
    return Status();
  }
  Status load_state(const StateDict& in) override { return state_->load(in, "exploration"); }

  double value() const { return state_->value(); }
  double average() const { return state_->average(); }
  double baseline() const { return state_->baseline(); }
  // The figure of E envs' post-episode observations [E * N, obs_width].
  double performance(const float* obs, int E, int N) const {
    double sum = 0.0;
    for (int e = 0; e < E; ++e)
      for (int l = 0; l < landmarks_; ++l) {
        double d = 1e30;
        for (int i = 0; i < N; ++i) {
          const float* o =
              obs + static_cast<int64_t>(e * N + i) * obs_width_ + landmark_offset_ + 2 * l;
          // sqrt of a sum of two exact squares (floats squared in double): one IEEE rounding each,
          // the same bits everywhere (glibc's hypot is not guaranteed to be).
          const double dx = o[0], dy = o[1];
          d = std::min(d, std::sqrt(dx * dx + dy * dy));
        }
        sum += covered_ ? (d < tau_ ? 1.0 : 0.0) : -d;
      }
    return landmarks_ > 0 && E > 0 ? sum / (static_cast<double>(E) * landmarks_) : 0.0;
  }
  double update(double figure) { return adaptive_ ? state_->update(figure) : state_->value(); }

 private:
  std::optional<gacrl::AdaptiveExploration> state_;
  int landmark_offset_ = 0, landmarks_ = 0, obs_width_ = 0;
  bool adaptive_ = true, covered_ = false;
  double tau_ = 0.15;
};

// ---- step-graph operators -------------------------------------------------------------------

constexpr In kObs = In::f32(0, "obs", "E, N, 6*N", "observations (env.observe obs)");
constexpr Uses kReadActor{"actor", kActorType, Access::kRead, "the actor"};

// A row block's tape and scratch (one per fixed block, warmed in open: process never allocates).
// Tapes do not move, so they live behind pointers (the workspaces sit in a vector).
struct BlockScratch {
  std::unique_ptr<nn::Tape<float>> tape = std::make_unique<nn::Tape<float>>();
  std::vector<float> entities, positions, onehot;
  std::vector<int32_t> entity_row, actions;
  std::vector<uint64_t> ids;
  gacrl::RadiusGraph graph;
  std::unique_ptr<gacrl::ValueWorkspace> values = std::make_unique<gacrl::ValueWorkspace>();
};

// What encode / message_pass / act share: the actor, E and N, per-block scratch. open() runs
// `run` once on every block at full size (warming the scratch); process() hands over the block.
class ActorRowsOp : public Operator {
 protected:
  Status open_rows(OpenContext& ctx) {
    MF_RETURN_IF_ERROR(kit::require_resource(ctx, "actor", actor_));
    MF_RETURN_IF_ERROR(kit::bind_agents(ctx, actor_->env(), kObs, &E_, &N_));
    latent_ = actor_->learner().config().policy.encoder.latent;
    dim_ = actor_->learner().config().policy.message_dim;
    blocks_.open(E_, ctx.block_rows(), [](BlockScratch&, int64_t) {});
    return Status();
  }
  const gacrl::Policy<float>& policy() const { return actor_->learner().policy(); }
  ActorResource* actor_ = nullptr;
  int E_ = 0, N_ = 0, latent_ = 0, dim_ = 0;
  kit::BlockWorkspaces<BlockScratch> blocks_;
};

class EncodeOp : public ActorRowsOp {
 public:
  static constexpr Out kLatent = Out::f32(0, "latent", "E, N, L", "the encoder's mu per agent");
  Status open(OpenContext& ctx) override {
    MF_RETURN_IF_ERROR(open_rows(ctx));
    std::vector<float> obs(static_cast<size_t>(E_) * N_ * actor_->env().obs_width, 0.0f);
    std::vector<float> out(static_cast<size_t>(E_) * N_ * latent_);
    for (size_t b = 0; b < blocks_.count(); ++b)
      run(blocks_[b], obs.data(), 0, static_cast<int>(blocks_.block_rows()), out.data());
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    auto ws = blocks_.of(ctx);
    if (!ws.ok()) return ws.status();
    const int eb = static_cast<int>(ctx.rows().begin), ee = static_cast<int>(ctx.rows().end);
    run(*ws.value(), ctx.in(kObs).f32(), eb, ee, ctx.out(kLatent).f32());
    return Status();
  }

 private:
  void run(BlockScratch& s, const float* obs, int eb, int ee, float* latent) const {
    const EntityLayout& lay = actor_->learner().config().layout;
    const int R = (ee - eb) * N_, M = lay.entities();
    s.entities.resize(static_cast<size_t>(R) * M * lay.channels());
    gacrl::build_entities(obs + static_cast<int64_t>(eb) * N_ * lay.obs_width, R, lay,
                          s.entities.data());
    gacrl::entity_rows(R, M, s.entity_row);
    s.tape->reset();
    const auto enc = policy().encoder().encode(
        *s.tape, s.tape->view(s.entities.data(), R * M, lay.channels()), s.entity_row, R);
    const auto mu = s.tape->value(enc.mu);
    float* out = latent + static_cast<int64_t>(eb) * N_ * latent_;
    for (int r = 0; r < R; ++r)
      for (int j = 0; j < latent_; ++j) out[static_cast<int64_t>(r) * latent_ + j] = mu(r, j);
  }
};

constexpr In kLatentIn = In::f32(1, "latent", "E, N, L", "gacrl.encode latent");

class MessagePassOp : public ActorRowsOp {
 public:
  static constexpr Out kState = Out::f32(
      0, "state", "E, N, D",
      "message state per agent after the rounds (an agent without neighbours aggregates zero)");
  static constexpr Out kSymbols = Out::i32(1, "symbols", "E, N", "the symbol each agent sent");
  static constexpr Out kAdjacency =
      Out::f32(2, "adjacency", "E, N, N", "1 at [e, i, j] for an edge j -> i (for recording)");
  static constexpr Param<bool> kGreedy = bool_param(
      "greedy", false, "send the most likely symbol (no Gumbel noise), e.g. for evaluation");

  Status open(OpenContext& ctx) override {
    MF_RETURN_IF_ERROR(open_rows(ctx));
    greedy_ = ctx.param(kGreedy);
    const int W = actor_->env().obs_width;
    std::vector<float> obs(static_cast<size_t>(E_) * N_ * W, 0.0f);
    std::vector<float> lat(static_cast<size_t>(E_) * N_ * latent_, 0.0f);
    std::vector<float> state(static_cast<size_t>(E_) * N_ * dim_), adj(lat.size() / latent_ * N_);
    std::vector<int32_t> sym(static_cast<size_t>(E_) * N_);
    const int B = static_cast<int>(blocks_.block_rows());
    for (size_t b = 0; b < blocks_.count(); ++b)
      for (const bool greedy : {false, true})  // both paths warm their scratch
        run(blocks_[b], obs.data(), lat.data(), 0, B, 0, 0, 0, greedy, state.data(), sym.data(),
            adj.data());
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    auto ws = blocks_.of(ctx);
    if (!ws.ok()) return ws.status();
    const TickInfo& t = ctx.tick();
    run(*ws.value(), ctx.in(kObs).f32(), ctx.in(kLatentIn).f32(),
        static_cast<int>(ctx.rows().begin), static_cast<int>(ctx.rows().end), t.seed, t.episode,
        t.step, greedy_, ctx.out(kState).f32(), ctx.out(kSymbols).i32(), ctx.out(kAdjacency).f32());
    return Status();
  }

 private:
  void run(BlockScratch& s, const float* obs, const float* latent, int eb, int ee, uint64_t seed,
           int64_t episode, int64_t step, bool greedy, float* state, int32_t* symbols,
           float* adjacency) const {
    const gacrl::ActorConfig& c = actor_->learner().config();
    const int W = c.layout.obs_width, R = (ee - eb) * N_, K = c.policy.symbols;
    const int64_t r0 = static_cast<int64_t>(eb) * N_;
    s.positions.resize(static_cast<size_t>(R) * 2);
    s.ids.resize(static_cast<size_t>(R));
    for (int r = 0; r < R; ++r) {
      const float* o = obs + (r0 + r) * W + c.position_offset;
      s.positions[2 * static_cast<size_t>(r)] = o[0];
      s.positions[2 * static_cast<size_t>(r) + 1] = o[1];
      // The id the update reproduces: t * E * N + e * N + i.
      s.ids[static_cast<size_t>(r)] = static_cast<uint64_t>(step * E_ * N_ + r0 + r);
    }
    s.graph.build(s.positions.data(), ee - eb, N_, c.radius);
    s.tape->reset();
    const nn::Var mu = s.tape->view(latent + r0 * latent_, R, latent_);
    const nn::Var logits = policy().speak(*s.tape, mu);
    nn::Var messages;
    if (greedy) {
      const auto l = s.tape->value(logits);
      s.onehot.assign(static_cast<size_t>(R) * K, 0.0f);
      for (int r = 0; r < R; ++r) {
        int best = 0;
        for (int k = 1; k < K; ++k)
          if (l(r, k) > l(r, best)) best = k;
        s.onehot[static_cast<size_t>(r) * K + best] = 1.0f;
      }
      messages = s.tape->view(s.onehot.data(), R, K);
    } else {
      const auto key = rng::StreamKey::make(seed, rng::stream_id("gacrl.message"),
                                            static_cast<uint64_t>(episode), 0);
      messages = s.tape->gumbel_softmax(logits, static_cast<float>(actor_->temperature_at(episode)),
                                        true, key, s.ids);
    }
    const auto st = s.tape->value(policy().message_state(*s.tape, messages, s.graph));
    const auto m = s.tape->value(messages);
    for (int r = 0; r < R; ++r) {
      for (int j = 0; j < dim_; ++j) state[(r0 + r) * dim_ + j] = st(r, j);
      int sym = 0;
      for (int k = 1; k < K; ++k)
        if (m(r, k) > m(r, sym)) sym = k;
      symbols[r0 + r] = sym;
    }
    s.graph.adjacency(adjacency + r0 * N_);
  }
  bool greedy_ = false;
};

class ActOp : public ActorRowsOp {
 public:
  static constexpr In kLatent = In::f32(0, "latent", "E, N, L", "gacrl.encode latent");
  static constexpr In kState = In::f32(1, "state", "E, N, D", "gacrl.message_pass state");
  static constexpr Out kActions =
      Out::i32(0, "actions", "E, N", "discrete actions 0 .. actions-1 of the env");
  static constexpr Out kLogProbs = Out::f32(1, "log_probs", "E, N", "log pi(a | o, messages)");
  static constexpr Param<bool> kGreedy = bool_param("greedy", false, "argmax instead of sampling");

  Status open(OpenContext& ctx) override {
    MF_RETURN_IF_ERROR(kit::require_resource(ctx, "actor", actor_));
    E_ = static_cast<int>(ctx.symbol("E"));
    N_ = static_cast<int>(ctx.symbol("N"));
    if (N_ != actor_->env().agents)
      return Status::error(ctx.node_id() + ": inputs have N = " + std::to_string(N_) +
                           " agents, the env has " + std::to_string(actor_->env().agents));
    latent_ = actor_->learner().config().policy.encoder.latent;
    dim_ = actor_->learner().config().policy.message_dim;
    greedy_ = ctx.param(kGreedy);
    blocks_.open(E_, ctx.block_rows(), [](BlockScratch&, int64_t) {});
    std::vector<float> lat(static_cast<size_t>(E_) * N_ * latent_, 0.0f);
    std::vector<float> st(static_cast<size_t>(E_) * N_ * dim_, 0.0f), lp(lat.size() / latent_);
    std::vector<int32_t> act(lp.size());
    for (size_t b = 0; b < blocks_.count(); ++b)
      run(blocks_[b], lat.data(), st.data(), 0, static_cast<int>(blocks_.block_rows()),
          rng::StreamKey{}, act.data(), lp.data());
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    auto ws = blocks_.of(ctx);
    if (!ws.ok()) return ws.status();
    const TickInfo& t = ctx.tick();
    const auto key =
        rng::StreamKey::make(t.seed, rng::stream_id("gacrl.act"), static_cast<uint64_t>(t.episode),
                             static_cast<uint64_t>(t.step));
    run(*ws.value(), ctx.in(kLatent).f32(), ctx.in(kState).f32(),
        static_cast<int>(ctx.rows().begin), static_cast<int>(ctx.rows().end), key,
        ctx.out(kActions).i32(), ctx.out(kLogProbs).f32());
    return Status();
  }

 private:
  void run(BlockScratch& s, const float* latent, const float* state, int eb, int ee,
           rng::StreamKey key, int32_t* actions, float* log_probs) const {
    const int R = (ee - eb) * N_;
    const int64_t r0 = static_cast<int64_t>(eb) * N_;
    s.tape->reset();
    const nn::Var logits =
        policy().act_logits(*s.tape, s.tape->view(latent + r0 * latent_, R, latent_),
                            s.tape->view(state + r0 * dim_, R, dim_));
    gacrl::pick_actions(s.tape->value(logits), static_cast<int>(r0), N_, key, greedy_,
                        actions + r0);
    const auto lp = s.tape->value(s.tape->categorical_log_prob(
        logits, std::span<const int32_t>(actions + r0, static_cast<size_t>(R))));
    for (int r = 0; r < R; ++r) log_probs[r0 + r] = lp(r, 0);
  }
  bool greedy_ = false;
};

class CriticOp : public Operator {
 public:
  static constexpr Out kValues = Out::f32(0, "values", "E, N", "V per agent row (critic scale)");
  Status open(OpenContext& ctx) override {
    MF_RETURN_IF_ERROR(kit::require_resource(ctx, "critic", critic_));
    MF_RETURN_IF_ERROR(kit::bind_agents(ctx, critic_->env(), kObs, &E_, &N_));
    blocks_.open(E_, ctx.block_rows(), [](BlockScratch&, int64_t) {});
    std::vector<float> obs(static_cast<size_t>(E_) * N_ * critic_->env().obs_width, 0.0f);
    std::vector<float> v(static_cast<size_t>(E_) * N_);
    for (size_t b = 0; b < blocks_.count(); ++b)
      critic_->learner().values(obs.data(), static_cast<int>(blocks_.block_rows()), N_, v.data(),
                                *blocks_[b].values);
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    auto ws = blocks_.of(ctx);
    if (!ws.ok()) return ws.status();
    const int64_t eb = ctx.rows().begin, W = critic_->env().obs_width;
    critic_->learner().values(ctx.in(kObs).f32() + eb * N_ * W, static_cast<int>(ctx.rows().size()),
                              N_, ctx.out(kValues).f32() + eb * N_, *ws.value()->values);
    return Status();
  }

 private:
  CriticResource* critic_ = nullptr;
  int E_ = 0, N_ = 0;
  kit::BlockWorkspaces<BlockScratch> blocks_;
};

class StoreOp : public Operator, public kit::RolloutStorePorts {
 public:
  Status open(OpenContext& ctx) override {
    MF_RETURN_IF_ERROR(kit::require_resource(ctx, "rollout", ro_));
    MF_RETURN_IF_ERROR(kit::require_resource(ctx, "actor", actor_));
    MF_RETURN_IF_ERROR(kit::bind_agents(ctx, actor_->env(), kObsTaken, &E_, &N_));
    MF_RETURN_IF_ERROR(ro_->check_dims(ctx.node_id(), E_, N_));
    return ro_->configure(actor_->env().obs_width, 0);  // the critic reads the same rows
  }
  Status process(ProcessContext& ctx) override {
    auto t = ro_->begin_step(ctx.node_id(), ctx.tick().step);
    if (!t.ok()) return t.status();
    std::memcpy(ro_->buffer().obs(t.value()), ctx.in(kObsTaken).f32(),
                sizeof(float) * static_cast<size_t>(E_) * N_ * actor_->env().obs_width);
    store_step(ctx, *ro_, t.value());
    return Status();
  }

 private:
  RolloutResource* ro_ = nullptr;
  ActorResource* actor_ = nullptr;
  int E_ = 0, N_ = 0;
};

// The coefficient in force as a metric, for metrics.accumulate's `extra` columns.
class ExplorationValuesOp : public Operator {
 public:
  static constexpr Out kValues = Out::metrics(0, "values", "entropy_coef");
  Status open(OpenContext& ctx) override {
    MF_RETURN_IF_ERROR(kit::require_resource(ctx, "exploration", ex_));
    MetricRecord& m = ctx.out_metrics(kValues);
    m.clear();
    m.add("entropy_coef");
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    ctx.out_metrics(kValues).set(0, ex_->value());
    return Status();
  }

 private:
  ExplorationResource* ex_ = nullptr;
};

// ---- update-graph operators -----------------------------------------------------------------

class AdaptOp : public Operator {
 public:
  static constexpr In kFinal = In::f32(0, "obs", "E, N, 6*N", "the post-episode observation");
  static constexpr Out kCoef = Out::f32(0, "entropy_coef", "1", "the coefficient for this update");
  static constexpr Out kStats =
      Out::metrics(1, "stats", "performance, its average, the coefficient");
  Status open(OpenContext& ctx) override {
    MF_RETURN_IF_ERROR(kit::require_resource(ctx, "exploration", ex_));
    E_ = static_cast<int>(ctx.symbol("E"));
    N_ = static_cast<int>(ctx.symbol("N"));
    MetricRecord& m = ctx.out_metrics(kStats);
    m.clear();
    for (const char* n :
         {"performance", "performance_average", "performance_baseline", "entropy_coef"})
      m.add(n);
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    const double figure = ex_->performance(ctx.in(kFinal).f32(), E_, N_);
    const double coef = ex_->update(figure);
    ctx.out(kCoef).f32()[0] = static_cast<float>(coef);
    MetricRecord& m = ctx.out_metrics(kStats);
    m.set(0, figure);
    m.set(1, ex_->average());
    m.set(2, ex_->baseline());
    m.set(3, coef);
    return Status();
  }

 private:
  ExplorationResource* ex_ = nullptr;
  int E_ = 0, N_ = 0;
};

constexpr In kReady = In::i32(0, "ready", "1", "advantages.ready");

class UpdateActorOp : public Operator {
 public:
  static constexpr In kCoef = In::f32(1, "entropy_coef", "1", "gacrl.adapt entropy_coef");
  static constexpr Out kStats = Out::metrics(0, "stats", "actor update statistics");
  Status open(OpenContext& ctx) override {
    MF_RETURN_IF_ERROR(kit::require_resource(ctx, "actor", actor_));
    MF_RETURN_IF_ERROR(kit::require_resource(ctx, "rollout", ro_));
    MetricRecord& m = ctx.out_metrics(kStats);
    m.clear();
    for (const char* n : {"policy_loss", "entropy", "vae_loss", "approx_kl", "grad_norm"}) m.add(n);
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    MF_RETURN_IF_ERROR(ro_->check_filled(ctx.node_id()));
    rl::RolloutBuffer& b = ro_->job_buffer();
    gacrl::ActorLearner& a = actor_->learner();
    const TickInfo& t = ctx.tick();
    a.set_lr(actor_->lr_at(t.episode));
    a.set_entropy_coef(ctx.in(kCoef).f32()[0]);
    gacrl::RolloutView v;
    v.steps = b.steps_stored();
    v.envs = ro_->envs();
    v.agents = ro_->agents();
    v.obs = b.obs(0);
    v.actions = b.actions(0);
    v.log_probs = b.log_probs(0);
    v.advantages = b.advantages();
    const auto key = rng::StreamKey::make(t.seed, rng::stream_id("gacrl.message"),
                                          static_cast<uint64_t>(t.episode), 0);
    const gacrl::ActorStats s = a.train(v, actor_->temperature_at(t.episode), key, t.seed,
                                        static_cast<uint64_t>(t.episode));
    actor_->count_gradient_steps(s.minibatches);
    int k = 0;
    for (double x : {s.policy_loss, s.entropy, s.vae_loss, s.approx_kl, s.grad_norm})
      ctx.out_metrics(kStats).set(k++, x);
    return Status();
  }

 private:
  ActorResource* actor_ = nullptr;
  RolloutResource* ro_ = nullptr;
};

class UpdateCriticOp : public Operator {
 public:
  static constexpr Out kStats = Out::metrics(0, "stats", "critic update statistics");
  Status open(OpenContext& ctx) override {
    MF_RETURN_IF_ERROR(kit::require_resource(ctx, "critic", critic_));
    MF_RETURN_IF_ERROR(kit::require_resource(ctx, "rollout", ro_));
    MetricRecord& m = ctx.out_metrics(kStats);
    m.clear();
    for (const char* n : {"value_loss", "grad_norm"}) m.add(n);
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    MF_RETURN_IF_ERROR(ro_->check_filled(ctx.node_id()));
    rl::RolloutBuffer& b = ro_->job_buffer();
    gacrl::CriticLearner& c = critic_->learner();
    const TickInfo& t = ctx.tick();
    c.set_lr(critic_->lr_at(t.episode));
    gacrl::ValueRolloutView v;
    v.steps = b.steps_stored();
    v.envs = ro_->envs();
    v.agents = ro_->agents();
    v.obs = b.obs(0);
    v.returns = b.returns();
    const gacrl::CriticStats s = c.train(v, t.seed, static_cast<uint64_t>(t.episode));
    critic_->count_gradient_steps(s.minibatches);
    ctx.out_metrics(kStats).set(0, s.value_loss);
    ctx.out_metrics(kStats).set(1, s.grad_norm);
    return Status();
  }

 private:
  CriticResource* critic_ = nullptr;
  RolloutResource* ro_ = nullptr;
};

Status register_gacrl(Registry& reg, const PluginOwner* owner) {
  MF_RETURN_IF_ERROR(
      reg.add_resource(ActorResource::contract(), kit::factory_of<ActorResource>(), owner));
  MF_RETURN_IF_ERROR(
      reg.add_resource(CriticResource::contract(), kit::factory_of<CriticResource>(), owner));
  MF_RETURN_IF_ERROR(reg.add_resource(RolloutResource::contract(kRolloutType),
                                      resource_factory_of<RolloutResource>(), owner));
  MF_RETURN_IF_ERROR(reg.add_resource(ExplorationResource::contract(),
                                      resource_factory_of<ExplorationResource>(), owner));
  const ShapeBinder actor_dims =
      bind_from_resource("actor", {{"L", "latent"}, {"D", "message_dim"}});
  const Uses read_critic{"critic", kCriticType, Access::kRead, "the critic"};
  const Uses read_rollout{"rollout", kRolloutType, Access::kRead, "the rollout"};
  MF_RETURN_IF_ERROR(reg.add_operator(
      ContractBuilder("gacrl.encode",
                      "Each agent's observation as 2-D entities through the actor's entity "
                      "encoder; the latent is mu (acting never conditions on the VAE's sampled "
                      "z). Shardable.")
          .inputs({kObs})
          .outputs({EncodeOp::kLatent})
          .uses(kReadActor)
          .shardable()
          .bind(actor_dims),
      operator_factory_of<EncodeOp>(), owner));
  MF_RETURN_IF_ERROR(reg.add_operator(
      ContractBuilder("gacrl.message_pass",
                      "Radius graph from the agents' positions (rebuilt every step), one "
                      "straight-through Gumbel-Softmax symbol per agent at the actor's "
                      "temperature (noise StreamKey(seed, \"gacrl.message\", episode, 0) for row "
                      "id step * E * N + e * N + i, which the update reproduces), embeddings "
                      "aggregated over the edges with the senders' offsets. Shardable.")
          .inputs({kObs, kLatentIn})
          .outputs({MessagePassOp::kState, MessagePassOp::kSymbols, MessagePassOp::kAdjacency})
          .params(MessagePassOp::kGreedy)
          .uses(kReadActor)
          .shardable()
          .bind(actor_dims),
      operator_factory_of<MessagePassOp>(), owner));
  MF_RETURN_IF_ERROR(reg.add_operator(
      ContractBuilder("gacrl.act",
                      "Softmax policy over the actions from [latent, message state]; sampled "
                      "with u = StreamKey(seed, \"gacrl.act\", episode, step).uniform(env, agent) "
                      "or argmax with greedy. Shardable.")
          .inputs({ActOp::kLatent, ActOp::kState})
          .outputs({ActOp::kActions, ActOp::kLogProbs})
          .params(ActOp::kGreedy)
          .uses(kReadActor)
          .shardable()
          .bind(actor_dims),
      operator_factory_of<ActOp>(), owner));
  MF_RETURN_IF_ERROR(reg.add_operator(
      ContractBuilder("gacrl.critic",
                      "Central critic values per agent row: own encoder, team mean over the "
                      "env's agents. Shardable.")
          .inputs({kObs})
          .outputs({CriticOp::kValues})
          .uses(read_critic)
          .shardable(),
      operator_factory_of<CriticOp>(), owner));
  MF_RETURN_IF_ERROR(reg.add_operator(
      ContractBuilder("gacrl.store",
                      "Appends one step to the rollout (cleared at step 0): observations (actor "
                      "and critic both read them), actions, log-probs, values, reward (raw or "
                      "shaped, whichever is connected), truncation flags.")
          .inputs({StoreOp::kObsTaken, StoreOp::kActionsTaken, StoreOp::kLogProbsTaken,
                   StoreOp::kValuesTaken, StoreOp::kReward, StoreOp::kTruncated})
          .outputs({StoreOp::kStored})
          .uses(Uses{"rollout", kRolloutType, Access::kWrite, "the rollout"},
                Uses{"actor", kActorType, Access::kRead, "the observation width"}),
      operator_factory_of<StoreOp>(), owner));
  MF_RETURN_IF_ERROR(reg.add_operator(
      ContractBuilder("gacrl.exploration_values",
                      "The entropy coefficient in force (set by the previous episode's "
                      "gacrl.adapt) as a metric for metrics.accumulate's extra columns.")
          .outputs({ExplorationValuesOp::kValues})
          .uses(Uses{"exploration", kExplorationType, Access::kRead, "the coefficient"}),
      operator_factory_of<ExplorationValuesOp>(), owner));
  MF_RETURN_IF_ERROR(
      kit::register_advantages(reg, owner, "gacrl.advantages", kRolloutType, kCriticType));
  MF_RETURN_IF_ERROR(reg.add_operator(
      ContractBuilder("gacrl.adapt",
                      "Folds the episode's performance figure (from the post-episode "
                      "observation) into the adaptive exploration; outputs the entropy "
                      "coefficient of this episode's actor update.")
          .inputs({AdaptOp::kFinal})
          .outputs({AdaptOp::kCoef, AdaptOp::kStats})
          .uses(Uses{"exploration", kExplorationType, Access::kWrite, "the coefficient"}),
      operator_factory_of<AdaptOp>(), owner));
  MF_RETURN_IF_ERROR(reg.add_operator(
      ContractBuilder("gacrl.update_actor",
                      "PPO epochs over (step, env) minibatches with all N agents of each (from "
                      "(seed, \"rl.minibatch\", episode, epoch)): clipped surrogate - "
                      "entropy_coef * entropy + vae_coef * VAE loss, the acting messages "
                      "reproduced exactly, gradient clipping, Adam at the scheduled lr.")
          .inputs({kReady, UpdateActorOp::kCoef})
          .outputs({UpdateActorOp::kStats})
          .uses(Uses{"actor", kActorType, Access::kWrite, "the actor to train"}, read_rollout),
      operator_factory_of<UpdateActorOp>(), owner));
  return reg.add_operator(
      ContractBuilder("gacrl.update_critic",
                      "Value epochs over (step, env) minibatches: the returns join ValueNorm, "
                      "then Huber regression on the normalised returns, gradient clipping, "
                      "Adam. Runs beside the actor update (different resources).")
          .inputs({kReady})
          .outputs({UpdateCriticOp::kStats})
          .uses(Uses{"critic", kCriticType, Access::kWrite, "the critic to train"}, read_rollout),
      operator_factory_of<UpdateCriticOp>(), owner);
}

}  // namespace

}  // namespace mf::gacrl_plugin

MF_PLUGIN("gacrl", "1.0.0", mf::gacrl_plugin::register_gacrl)
