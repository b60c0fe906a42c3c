#include "plugins/ppo_common/ppo_plugin.h"

#include <array>
#include <functional>
#include <string>
#include <vector>

#include "base/counter_rng.h"
#include "graph/contract_builder.h"
#include "operators/ppo/actor.h"
#include "operators/ppo/critic.h"
#include "operators/ppo/inputs.h"
#include "plugins/kit/kit.h"
#include "plugins/kit/on_policy.h"

namespace mf::ppo_plugin {

namespace {

using kit::RolloutResource;

const char* kind_name(ppo::CriticKind k) {
  return k == ppo::CriticKind::kCentralised ? "centralised" : "independent";
}

// PPO parameters beside the kit's network parameters, then `extra`.
template <class... P>
std::vector<ParamSpec> ppo_params(const P&... extra) {
  return params_of(
      int_param("epochs", 10, "PPO epochs per update").range(1, 1000),
      int_param("minibatches", 1, "minibatches per epoch").range(1, 4096),
      int_param("update_blocks", 1,
                "compute each minibatch's gradient in this many fixed blocks of envs on the "
                "executor's threads, added in block order (same numbers for any thread count; "
                "must divide the env's envs; 1: one tape, the default)")
          .range(1, 4096),
      bool_param("feature_norm", false,
                 "LayerNorm on the network input (MAPPO's feature normalisation; off by default, "
                 "see docs/learning.md)"),
      bool_param("normalize_inputs", false,
                 "running mean/std input normalisation (frozen per rollout; off by default, see "
                 "docs/learning.md)"),
      extra...);
}

// The config both networks share; `net` is the one this resource builds.
Result<ppo::PpoConfig> base_config(const ResourceContext& ctx, const EnvShape& env,
                                   ppo::CriticKind kind, ppo::NetConfig ppo::PpoConfig::*net_of) {
  MF_RETURN_IF_ERROR(kit::require_discrete_actions(ctx, env));
  ppo::PpoConfig c;
  c.critic = kind;
  ppo::NetConfig& net = c.*net_of;
  net.hidden = static_cast<int>(ctx.param_int("hidden"));
  net.layers = static_cast<int>(ctx.param_int("layers"));
  c.epochs = static_cast<int>(ctx.param_int("epochs"));
  c.minibatches = static_cast<int>(ctx.param_int("minibatches"));
  c.update_blocks = static_cast<int>(ctx.param_int("update_blocks"));
  if (env.job_envs % c.update_blocks != 0)
    return Status::error("parameter 'update_blocks' (" + std::to_string(c.update_blocks) +
                         ") must divide the env's envs (" + std::to_string(env.job_envs) +
                         "): each block is a fixed set of whole envs");
  const int ranks = ctx.collective ? ctx.collective->size() : 1;
  if (c.update_blocks % ranks != 0)
    return Status::error("parameter 'update_blocks' (" + std::to_string(c.update_blocks) +
                         ") must be a multiple of the job's " + std::to_string(ranks) +
                         " ranks: each rank computes whole blocks");
  c.max_grad_norm = ctx.param_double("max_grad_norm");
  c.feature_norm = ctx.param_bool("feature_norm");
  c.normalize_inputs = ctx.param_bool("normalize_inputs");
  if (ranks > 1 && c.normalize_inputs)
    return Status::error(
        "parameter 'normalize_inputs' is not supported in data-parallel "
        "training: its running statistics would need every rank's inputs");
  return c;
}

ppo::TaskShape task_of(const EnvShape& s) {
  return ppo::TaskShape{s.agents, s.obs_width, s.state_width, s.action.actions};
}

// The actor's and the critic's configs from their resolved parameters (open_network and the
// memory estimate).
Result<ppo::PpoConfig> actor_config(const ResourceContext& ctx, const EnvShape& env,
                                    ppo::CriticKind kind) {
  auto r = base_config(ctx, env, kind, &ppo::PpoConfig::actor_net);
  if (!r.ok()) return r.status();
  ppo::PpoConfig& c = r.value();
  c.lr_actor = ctx.param_double("lr");
  c.clip = ctx.param_double("clip");
  c.entropy_coef = ctx.param_double("entropy_coef");
  c.actor_agent_id = ctx.param_bool("agent_id");
  if (ctx.param_string("encoder") == "entity") {
    auto trunk = kit::entity_trunk(ctx, env);
    if (!trunk.ok()) return trunk.status();
    c.actor_entities = trunk.value();
  }
  if (std::string e = c.check(); !e.empty()) return Status::error(ctx.name + ": " + e);
  return c;
}

Result<ppo::PpoConfig> critic_config(const ResourceContext& ctx, const EnvShape& env,
                                     ppo::CriticKind kind) {
  auto r = base_config(ctx, env, kind, &ppo::PpoConfig::critic_net);
  if (!r.ok()) return r.status();
  ppo::PpoConfig& c = r.value();
  c.lr_critic = ctx.param_double("lr");
  c.value_clip = ctx.param_double("value_clip");
  c.use_value_clip = c.value_clip > 0;
  if (!c.use_value_clip) c.value_clip = 0.2;  // unused, keeps check() happy
  c.huber_delta = ctx.param_double("huber_delta");
  c.use_value_norm = ctx.param_bool("value_norm");
  if (kind == ppo::CriticKind::kIndependent) c.critic_agent_id = ctx.param_bool("agent_id");
  if (std::string e = c.check(); !e.empty()) return Status::error(ctx.name + ": " + e);
  return c;
}

// "hidden 64 x 2 layers" of a network.
std::string shape_text(const ppo::NetConfig& n) {
  return "hidden " + std::to_string(n.hidden) + " x " + std::to_string(n.layers) + " layers";
}

// The actor's input network, in its memory line.
std::string actor_text(const ppo::PpoConfig& c) {
  std::string t = shape_text(c.actor_net);
  if (!c.actor_entities) return t;
  const gacrl::EncoderConfig& e = c.actor_entities->encoder;
  return t + " on an entity encoder (" + std::to_string(e.hidden) + " x " +
         std::to_string(e.layers) + " per entity, latent " + std::to_string(e.latent) + ")";
}

// Data-parallel training: the network computes its rank's share of the update blocks and
// exchanges them over its own channel (the actor's and the critic's updates run at once).
template <class Net>
void join_ranks(const ResourceContext& ctx, Net& net, std::unique_ptr<Collective::Channel>& ch) {
  if (ctx.collective == nullptr || ctx.collective->size() == 1) return;
  ch = ctx.collective->open_channel();
  net.set_ranks(ctx.collective->rank(), ctx.collective->size(), ch.get());
}

class ActorResource : public kit::NetworkOf<ppo::PpoActor> {
 public:
  explicit ActorResource(ppo::CriticKind kind) : kind_(kind) {}
  // For UpdateOp: slot, the network's rollout inputs and its metrics (the network is net()).
  static constexpr const char* kSlot = "actor";
  static constexpr std::array kMetrics = {"policy_loss", "entropy", "approx_kl", "clip_fraction",
                                          "grad_norm"};
  static const float* inputs(rl::RolloutBuffer& b, int t) { return b.obs(t); }
  static std::array<double, 5> metrics(const ppo::ActorStats& s) {
    return {s.policy_loss, s.entropy, s.approx_kl, s.clip_fraction, s.grad_norm};
  }

 protected:
  Status open_network(const ResourceContext& ctx) override {
    auto c = actor_config(ctx, env(), kind_);
    if (!c.ok()) return c.status();
    // A swap between an MLP actor and an entity-encoder one loads other shapes: rebuilt.
    set_variant("actor_encoder", c.value().actor_entities ? "entity" : "mlp", "actor");
    make_net(c.value(), task_of(env()), init_seed());
    join_ranks(ctx, net(), channel_);
    return Status();
  }

 private:
  ppo::CriticKind kind_;
  std::unique_ptr<Collective::Channel> channel_;
};

class CriticResource : public kit::NetworkOf<ppo::PpoCritic>, public kit::ValueNormSource {
 public:
  explicit CriticResource(ppo::CriticKind kind) : kind_(kind) {}
  static constexpr const char* kSlot = "critic";
  static constexpr std::array kMetrics = {"value_loss", "grad_norm", "clip_fraction"};
  static const float* inputs(rl::RolloutBuffer& b, int t) { return b.critic_input(t); }
  static std::array<double, 3> metrics(const ppo::CriticStats& s) {
    return {s.value_loss, s.grad_norm, s.clip_fraction};
  }
  const rl::RunningNorm* value_norm() const override { return net().value_norm(); }
  const void* find_interface(std::string_view id) const override {
    if (id == kit::ValueNormSource::kInterfaceId) return static_cast<const ValueNormSource*>(this);
    return NetworkResource::find_interface(id);
  }

 protected:
  Status open_network(const ResourceContext& ctx) override {
    auto c = critic_config(ctx, env(), kind_);
    if (!c.ok()) return c.status();
    // An IPPO -> MAPPO swap loads the other kind's critic, whose input differs: rebuilt.
    set_variant("critic_kind", kind_name(kind_), "critic");
    make_net(c.value(), task_of(env()), init_seed());
    join_ranks(ctx, net(), channel_);
    return Status();
  }

 private:
  ppo::CriticKind kind_;
  std::unique_ptr<Collective::Channel> channel_;
};

// ---- operators ------------------------------------------------------------------------------

constexpr In kObs = In::f32(0, "obs", "E, N, 6*N", "observations (env.observe obs)");

class ActOp : public Operator {
 public:
  static constexpr Out kActions =
      Out::i32(0, "actions", "E, N", "discrete actions 0 .. actions-1 of the env");
  static constexpr Out kLogProbs = Out::f32(1, "log_probs", "E, N", "log pi(a | o)");
  static constexpr Param<bool> kGreedy = bool_param("greedy", false, "argmax instead of sampling");

  Status open(OpenContext& ctx) override {
    MF_RETURN_IF_ERROR(kit::require_resource(ctx, "actor", res_));
    greedy_ = ctx.param(kGreedy);
    const ppo::PpoActor& a = res_->net();
    return rows_.open(ctx, res_->env(), kObs, a.input_dim(), [&](nn::Workspace<float>& ws, int n) {
      std::vector<int32_t> act(static_cast<size_t>(n));
      std::vector<float> logp(act.size());
      a.act_rows(0, n, rows_.input(), rng::StreamKey{}, false, act.data(), logp.data(), ws);
    });
  }
  Status process(ProcessContext& ctx) override {
    auto b = rows_.block(ctx);
    if (!b.ok()) return b.status();
    const ppo::PpoActor& a = res_->net();
    ppo::build_actor_input_rows(a.config(), a.shape(), b->env_begin, b->env_end, ctx.in(kObs).f32(),
                                rows_.input());
    const TickInfo& t = ctx.tick();
    const rng::StreamKey key =
        rng::StreamKey::make(t.seed, rng::stream_id("ppo.act"), static_cast<uint64_t>(t.episode),
                             static_cast<uint64_t>(t.step));
    a.act_rows(b->begin, b->end, rows_.input(), key, greedy_, ctx.out(kActions).i32(),
               ctx.out(kLogProbs).f32(), *b->ws, res_->env().first_env);
    return Status();
  }

 private:
  ActorResource* res_ = nullptr;
  bool greedy_ = false;
  kit::AgentRows<nn::Workspace<float>> rows_;
};

class ValueOp : public Operator {
 public:
  static constexpr Out kValues = Out::f32(0, "values", "E, N", "V per agent row");

  Status open(OpenContext& ctx) override {
    MF_RETURN_IF_ERROR(kit::require_resource(ctx, "critic", res_));
    task_ = task_of(res_->env());
    const ppo::PpoCritic& c = res_->net();
    return rows_.open(ctx, res_->env(), kObs, c.input_dim(), [&](nn::Workspace<float>& ws, int n) {
      std::vector<float> v(static_cast<size_t>(n));
      c.values_rows(0, n, rows_.input(), v.data(), ws);
    });
  }
  Status process(ProcessContext& ctx) override {
    auto b = rows_.block(ctx);
    if (!b.ok()) return b.status();
    const ppo::PpoCritic& c = res_->net();
    ppo::build_critic_input_rows(c.config(), task_, b->env_begin, b->env_end, ctx.in(kObs).f32(),
                                 rows_.input());
    c.values_rows(b->begin, b->end, rows_.input(), ctx.out(kValues).f32(), *b->ws);
    return Status();
  }

 private:
  CriticResource* res_ = nullptr;
  ppo::TaskShape task_;
  kit::AgentRows<nn::Workspace<float>> rows_;
};

class StoreOp : public Operator, public kit::RolloutStorePorts {
 public:
  Status open(OpenContext& ctx) override {
    MF_RETURN_IF_ERROR(kit::require_resource(ctx, "actor", actor_));
    MF_RETURN_IF_ERROR(kit::require_resource(ctx, "critic", critic_));
    MF_RETURN_IF_ERROR(kit::require_resource(ctx, "rollout", ro_));
    MF_RETURN_IF_ERROR(kit::bind_agents(ctx, actor_->env(), kObsTaken, &E_, &N_));
    MF_RETURN_IF_ERROR(kit::bind_agents(ctx, critic_->env(), kObsTaken, &E_, &N_));
    MF_RETURN_IF_ERROR(ro_->check_dims(ctx.node_id(), E_, N_));
    task_ = task_of(critic_->env());
    return ro_->configure(actor_->net().input_dim(), critic_->net().input_dim());
  }
  Status process(ProcessContext& ctx) override {
    auto t = ro_->begin_step(ctx.node_id(), ctx.tick().step);
    if (!t.ok()) return t.status();
    rl::RolloutBuffer& b = ro_->buffer();
    const float* obs = ctx.in(kObsTaken).f32();
    const ppo::PpoActor& a = actor_->net();
    ppo::build_actor_input_rows(a.config(), a.shape(), 0, E_, obs, b.obs(t.value()));
    ppo::build_critic_input_rows(critic_->net().config(), task_, 0, E_, obs,
                                 b.critic_input(t.value()));
    store_step(ctx, *ro_, t.value());
    return Status();
  }

 private:
  ActorResource* actor_ = nullptr;
  CriticResource* critic_ = nullptr;
  RolloutResource* ro_ = nullptr;
  ppo::TaskShape task_;
  int E_ = 0, N_ = 0;
};

constexpr In kReady = In::i32(0, "ready", "1", "advantages.ready");
constexpr Out kStats = Out::metrics(0, "stats", "update statistics");

// Folds the rollout's inputs into the input normaliser, trains at the scheduled lr, commits the
// statistics and counts the optimiser steps (once per update: allocation here is not per agent).
template <class Res>
class UpdateOp : public Operator {
 public:
  Status open(OpenContext& ctx) override {
    MF_RETURN_IF_ERROR(kit::require_resource(ctx, Res::kSlot, net_));
    MF_RETURN_IF_ERROR(kit::require_resource(ctx, "rollout", ro_));
    MetricRecord& m = ctx.out_metrics(kStats);
    m.clear();
    for (const char* name : Res::kMetrics) m.add(name);
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    MF_RETURN_IF_ERROR(ro_->check_filled(ctx.node_id()));
    rl::RolloutBuffer& b = ro_->job_buffer();
    auto& n = net_->net();
    const int64_t rows = static_cast<int64_t>(b.config().rows());
    for (int t = 0; t < b.steps_stored(); ++t) n.observe_inputs(Res::inputs(b, t), rows);
    n.set_lr(net_->lr_at(ctx.tick().episode));
    const auto s = n.train(
        b, ctx.tick().seed, static_cast<uint64_t>(ctx.tick().episode),
        [](int blocks, const std::function<void(int)>& fn) { kit::for_each_block(blocks, fn); });
    n.commit_input_stats();
    net_->count_gradient_steps(s.minibatches);
    int k = 0;
    for (double v : Res::metrics(s)) ctx.out_metrics(kStats).set(k++, v);
    return Status();
  }

 private:
  Res* net_ = nullptr;
  RolloutResource* ro_ = nullptr;
};

}  // namespace

Status register_ppo_plugin(Registry& reg, const PluginOwner* owner, const std::string& p,
                           ppo::CriticKind kind) {
  const std::string algo = kind == ppo::CriticKind::kCentralised ? "MAPPO" : "IPPO";
  const bool central = kind == ppo::CriticKind::kCentralised;
  const std::string actor_t = p + ".actor", critic_t = p + ".critic", rollout_t = p + ".rollout";
  ResourceContract actor_contract = kit::NetworkResource::contract(
      actor_t,
      algo +
          " shared-parameter categorical actor (PpoActor) with its Adam optimiser; "
          "identical across mappo and ippo, so a swap keeps it. Init from (seed + "
          "seed_offset).",
      "actor",
      ppo_params(float_param("clip", 0.2, "surrogate ratio clip").range(0.0, 10.0),
                 float_param("entropy_coef", 0.01, "entropy bonus weight").range(0.0, 100.0),
                 bool_param("agent_id", false,
                            "append a one-hot agent id to the actor's observation (EPyMARL's "
                            "obs_agent_id), so the shared policy can differ per agent"),
                 choice_param("encoder", "mlp", {"mlp", "entity"},
                              "what the actor's MLP reads: the flat observation (mlp), or the "
                              "mean-pooled latent of an entity encoder over the observation's "
                              "landmarks and agents (entity, GACRL's encoder without its VAE "
                              "head; docs/learning.md section 11)"),
                 kit::kEntityHidden, kit::kEntityLayers, kit::kEntityLatent));
  actor_contract.memory = kit::network_memory(
      [kind](const ResourceContext& ctx, const EnvShape& env) -> Result<MemoryPart> {
        auto c = actor_config(ctx, env, kind);
        if (!c.ok()) return c.status();
        const nn::NetworkBytes b = ppo::PpoActor::bytes_for(c.value(), task_of(env));
        return MemoryPart{b.held, "actor network (" + actor_text(c.value()) + ")",
                          /*on_first_write=*/false, b.saved};
      });
  MF_RETURN_IF_ERROR(
      reg.add_resource(std::move(actor_contract), kit::factory_of<ActorResource>(kind), owner));
  std::vector<ParamSpec> critic_extra = ppo_params(
      float_param("value_clip", 0.0,
                  "value clipping around the rollout's values, normalised scale (0 = off, the "
                  "default: see docs/learning.md)")
          .range(0.0, 100.0),
      float_param("huber_delta", 10.0, "Huber delta").range(1e-6, 1e9),
      bool_param("value_norm", false,
                 "ValueNorm on the value targets (off by default: see docs/learning.md)"));
  if (!central)
    critic_extra.push_back(bool_param("agent_id", false, "append a one-hot agent id").spec());
  ResourceContract critic_contract = kit::NetworkResource::contract(
      critic_t,
      algo + " value critic (PpoCritic, " + kind_name(kind) +
          (central ? ": env state + agent one-hot"
                   : ": the agent's own observation (+ optional one-hot)") +
          ") with Adam and ValueNorm. Loading another kind's state rebuilds it (logged).",
      "critic", std::move(critic_extra), {std::string(kit::ValueNormSource::kInterfaceId)});
  critic_contract.memory = kit::network_memory(
      [kind](const ResourceContext& ctx, const EnvShape& env) -> Result<MemoryPart> {
        auto c = critic_config(ctx, env, kind);
        if (!c.ok()) return c.status();
        const nn::NetworkBytes b = ppo::PpoCritic::bytes_for(c.value(), task_of(env));
        return MemoryPart{b.held, "critic network (" + shape_text(c.value().critic_net) + ")",
                          /*on_first_write=*/false, b.saved};
      });
  MF_RETURN_IF_ERROR(
      reg.add_resource(std::move(critic_contract), kit::factory_of<CriticResource>(kind), owner));
  MF_RETURN_IF_ERROR(reg.add_resource(RolloutResource::contract(rollout_t),
                                      resource_factory_of<RolloutResource>(), owner));

  const Uses read_actor{"actor", actor_t, Access::kRead, "the policy"};
  const Uses read_critic{"critic", critic_t, Access::kRead, "the critic"};
  const Uses write_rollout{"rollout", rollout_t, Access::kWrite, "the rollout"};
  const Uses read_rollout{"rollout", rollout_t, Access::kRead, "the rollout"};
  MF_RETURN_IF_ERROR(reg.add_operator(
      ContractBuilder(p + ".act",
                      "Sample (or argmax with greedy) an action per agent row; u from "
                      "StreamKey(seed, \"ppo.act\", episode, step).uniform(env, agent). "
                      "Shardable.")
          .inputs({kObs})
          .outputs({ActOp::kActions, ActOp::kLogProbs})
          .params(ActOp::kGreedy)
          .uses(read_actor)
          .shardable(),
      operator_factory_of<ActOp>(), owner));
  MF_RETURN_IF_ERROR(reg.add_operator(
      ContractBuilder(p + ".value",
                      "Critic values per agent row (critic scale) of observations; " +
                          std::string(central ? "the centralised input is the env state (= all N "
                                                "observations) + agent one-hot"
                                              : "the independent input is the agent's own "
                                                "observation") +
                          ". Shardable.")
          .inputs({kObs})
          .outputs({ValueOp::kValues})
          .uses(read_critic)
          .shardable(),
      operator_factory_of<ValueOp>(), owner));
  MF_RETURN_IF_ERROR(reg.add_operator(
      ContractBuilder(p + ".store",
                      "Appends one step to the rollout (cleared at step 0 of each episode): actor "
                      "and critic inputs built from obs, actions, log-probs, values, reward (raw "
                      "or shaped — whichever is connected), truncation flags. Bootstrap values "
                      "are added by advantages.")
          .inputs({StoreOp::kObsTaken, StoreOp::kActionsTaken, StoreOp::kLogProbsTaken,
                   StoreOp::kValuesTaken, StoreOp::kReward, StoreOp::kTruncated})
          .outputs({StoreOp::kStored})
          .uses(write_rollout, Uses{"actor", actor_t, Access::kRead, "actor input layout"},
                Uses{"critic", critic_t, Access::kRead, "critic input layout"}),
      operator_factory_of<StoreOp>(), owner));
  MF_RETURN_IF_ERROR(kit::register_advantages(reg, owner, p + ".advantages", rollout_t, critic_t));
  MF_RETURN_IF_ERROR(reg.add_operator(
      ContractBuilder(p + ".update_actor",
                      "PPO clipped-surrogate epochs on the rollout (minibatches from (seed, "
                      "\"rl.minibatch\", episode, epoch)); then the rollout's inputs join the "
                      "input normaliser.")
          .inputs({kReady})
          .outputs({kStats})
          .uses(Uses{"actor", actor_t, Access::kWrite, "the actor to train"}, read_rollout),
      operator_factory_of<UpdateOp<ActorResource>>(), owner));
  return reg.add_operator(
      ContractBuilder(p + ".update_critic",
                      "PPO value epochs (clipped Huber, ValueNorm) on the rollout, same "
                      "minibatches as the actor; then the rollout's inputs join the input "
                      "normaliser.")
          .inputs({kReady})
          .outputs({kStats})
          .uses(Uses{"critic", critic_t, Access::kWrite, "the critic to train"}, read_rollout),
      operator_factory_of<UpdateOp<CriticResource>>(), owner);
}

}  // namespace mf::ppo_plugin
