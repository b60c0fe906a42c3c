#include "plugins/ppo_common/ppo_plugin.h"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "base/counter_rng.h"
#include "graph/env_shape.h"
#include "graph/operator.h"
#include "graph/report.h"
#include "graph/resource.h"
#include "operators/ppo/actor.h"
#include "operators/ppo/critic.h"
#include "operators/ppo/inputs.h"
#include "operators/rl/rollout_buffer.h"

namespace mf::ppo_plugin {

namespace {

using nlohmann::json;

const char* kind_name(ppo::CriticKind k) {
  return k == ppo::CriticKind::kCentralised ? "centralised" : "independent";
}

ParamSpec pspec(std::string name, ParamKind kind, json def, std::optional<double> lo,
                std::optional<double> hi, std::string doc) {
  ParamSpec p;
  p.name = std::move(name);
  p.kind = kind;
  p.default_value = std::move(def);
  p.min = lo;
  p.max = hi;
  p.doc = std::move(doc);
  return p;
}

PortSpec port(std::string name, std::string_view type, std::vector<std::string> shape,
              std::string doc) {
  return PortSpec{std::move(name), std::string(type), std::move(shape), std::move(doc), false};
}

// What the PPO resources take from the env they depend on: the resource named by their `env`
// parameter, through its mf.env_shape capability (declared as the dependency `env_dependency`).
struct EnvDims {
  int agents = 0, envs = 0, max_cycles = 0;
  ppo::TaskShape task;  // observation / state widths and discrete actions
};

ResourceDependency env_dependency() {
  return ResourceDependency{"env", std::string(EnvShape::kInterfaceId),
                            "the env whose shape (agents, widths, actions) sizes this resource"};
}

Result<EnvDims> env_from_dependency(const ResourceContext& ctx) {
  auto shape = ctx.dependency<EnvShape>("env");
  if (!shape.ok()) return shape.status();
  const EnvShape& s = *shape.value();
  if (s.action.kind != ActionKind::kDiscrete)
    return Status::error(ctx.name + ": parameter env names '" + ctx.param_string("env") +
                         "', whose action space is continuous; this PPO samples discrete actions");
  EnvDims d;
  d.agents = s.agents;
  d.envs = s.envs;
  d.max_cycles = s.episode_length;
  d.task.agents = s.agents;
  d.task.obs_dim = s.obs_width;
  d.task.state_dim = s.state_width;
  d.task.actions = s.action.actions;
  return d;
}

std::vector<ParamSpec> net_params(const std::string& who) {
  return {
      pspec("env", ParamKind::kString, "env", {}, {},
            "name of the env resource (providing mf.env_shape) whose shape sets N and the widths"),
      pspec("hidden", ParamKind::kInt, 64, 1, 4096, "hidden units per layer"),
      pspec("layers", ParamKind::kInt, 2, 1, 16, "hidden layers"),
      pspec("lr", ParamKind::kFloat, 7e-4, 0.0, 1.0, "Adam learning rate of the " + who),
      pspec("lr_final", ParamKind::kFloat, 0.0, 0.0, 1.0,
            "learning rate reached after lr_decay_episodes (linear decay, as MAPPO's "
            "use_linear_lr_decay)"),
      pspec("lr_decay_episodes", ParamKind::kInt, 0, 0, 1e15,
            "schedule episodes over which lr decays linearly to lr_final: the update of "
            "schedule episode e uses lr + (lr_final - lr) min(1, e / lr_decay_episodes); 0 = "
            "constant lr"),
      pspec("epochs", ParamKind::kInt, 10, 1, 1000, "PPO epochs per update"),
      pspec("minibatches", ParamKind::kInt, 1, 1, 4096, "minibatches per epoch"),
      pspec("max_grad_norm", ParamKind::kFloat, 10.0, 0.0, 1e9, "gradient-norm clip (0 = off)"),
      pspec("feature_norm", ParamKind::kBool, false, {}, {},
            "LayerNorm on the network input (MAPPO's feature normalisation; off by default, "
            "see docs/learning.md)"),
      pspec("normalize_inputs", ParamKind::kBool, false, {}, {},
            "running mean/std input normalisation (frozen per rollout; off by default, see "
            "docs/learning.md)"),
      pspec("seed_offset", ParamKind::kInt, 0, 0, 1e15, "added to the pipeline seed for the init"),
  };
}

void common_config(const ResourceContext& ctx, ppo::PpoConfig& c, ppo::NetConfig& net) {
  net.hidden = static_cast<int>(ctx.param_int("hidden"));
  net.layers = static_cast<int>(ctx.param_int("layers"));
  c.epochs = static_cast<int>(ctx.param_int("epochs"));
  c.minibatches = static_cast<int>(ctx.param_int("minibatches"));
  c.max_grad_norm = ctx.param_double("max_grad_norm");
  c.feature_norm = ctx.param_bool("feature_norm");
  c.normalize_inputs = ctx.param_bool("normalize_inputs");
}

// The linear learning-rate decay of net_params: a function of the schedule episode only, so a
// resumed or swapped run needs no extra state.
struct LrSchedule {
  double lr = 0, lr_final = 0;
  int64_t decay_episodes = 0;
  static LrSchedule of(const ResourceContext& ctx) {
    return {ctx.param_double("lr"), ctx.param_double("lr_final"),
            ctx.param_int("lr_decay_episodes")};
  }
  double at(int64_t episode) const {
    if (decay_episodes <= 0) return lr;
    const double f =
        std::min(1.0, static_cast<double>(episode) / static_cast<double>(decay_episodes));
    return lr + (lr_final - lr) * f;
  }
};

// ---- resources ---------------------------------------------------------------------------

class ActorResource : public Resource, public CounterSource {
 public:
  explicit ActorResource(ppo::CriticKind kind) : kind_(kind) {}
  Status open(const ResourceContext& ctx) override {
    auto d = env_from_dependency(ctx);
    if (!d.ok()) return d.status();
    ppo::PpoConfig c;
    c.critic = kind_;
    common_config(ctx, c, c.actor_net);
    c.lr_actor = ctx.param_double("lr");
    lr_ = LrSchedule::of(ctx);
    c.clip = ctx.param_double("clip");
    c.entropy_coef = ctx.param_double("entropy_coef");
    if (std::string e = c.check(); !e.empty()) return Status::error(ctx.name + ": " + e);
    shape_ = d.value().task;
    actor_ = std::make_unique<ppo::PpoActor>(
        c, shape_, ctx.seed + static_cast<uint64_t>(ctx.param_int("seed_offset")));
    return Status();
  }
  Status save_state(StateDict& out) const override {
    if (!actor_) return Status::error("actor is not open");
    actor_->save_state(out, "");
    out.ints["gradient_steps"] = gradient_steps_;
    return Status();
  }
  Status load_state(const StateDict& in) override {
    if (!actor_) return Status::error("actor is not open");
    MF_RETURN_IF_ERROR(actor_->load_state(in, ""));
    auto g = in.ints.find("gradient_steps");
    gradient_steps_ = g == in.ints.end() ? 0 : g->second;
    return Status();
  }
  const void* find_interface(std::string_view id) const override {
    return id == CounterSource::kInterfaceId ? static_cast<const CounterSource*>(this) : nullptr;
  }
  // CounterSource: optimiser steps taken by this actor (part of the state).
  void add_counters(std::map<std::string, int64_t>& out) const override {
    out["gradient_steps"] += gradient_steps_;
  }
  void count_gradient_steps(int64_t n) { gradient_steps_ += n; }
  ppo::PpoActor& actor() { return *actor_; }
  const ppo::TaskShape& shape() const { return shape_; }
  const LrSchedule& lr() const { return lr_; }

 private:
  ppo::CriticKind kind_;
  ppo::TaskShape shape_;
  LrSchedule lr_;
  std::unique_ptr<ppo::PpoActor> actor_;
  int64_t gradient_steps_ = 0;
};

class CriticResource : public Resource, public CounterSource {
 public:
  explicit CriticResource(ppo::CriticKind kind) : kind_(kind) {}
  Status open(const ResourceContext& ctx) override {
    name_ = ctx.name;
    auto d = env_from_dependency(ctx);
    if (!d.ok()) return d.status();
    ppo::PpoConfig c;
    c.critic = kind_;
    common_config(ctx, c, c.critic_net);
    c.lr_critic = ctx.param_double("lr");
    lr_ = LrSchedule::of(ctx);
    c.value_clip = ctx.param_double("value_clip");
    c.use_value_clip = c.value_clip > 0;
    if (!c.use_value_clip) c.value_clip = 0.2;  // unused, keeps check() happy
    c.huber_delta = ctx.param_double("huber_delta");
    c.use_value_norm = ctx.param_bool("value_norm");
    if (kind_ == ppo::CriticKind::kIndependent) c.critic_agent_id = ctx.param_bool("agent_id");
    if (std::string e = c.check(); !e.empty()) return Status::error(ctx.name + ": " + e);
    shape_ = d.value().task;
    critic_ = std::make_unique<ppo::PpoCritic>(
        c, shape_, ctx.seed + static_cast<uint64_t>(ctx.param_int("seed_offset")));
    return Status();
  }
  Status save_state(StateDict& out) const override {
    if (!critic_) return Status::error("critic is not open");
    critic_->save_state(out, "");
    out.strings["critic_kind"] = kind_name(kind_);
    out.ints["gradient_steps"] = gradient_steps_;
    return Status();
  }
  Status load_state(const StateDict& in) override {
    if (!critic_) return Status::error("critic is not open");
    // The run's optimiser-step count carries over even when the critic is rebuilt.
    auto g = in.ints.find("gradient_steps");
    gradient_steps_ = g == in.ints.end() ? 0 : g->second;
    auto it = in.strings.find("critic_kind");
    if (it != in.strings.end() && it->second != kind_name(kind_)) {
      // Another algorithm's critic (e.g. IPPO -> MAPPO swap): its input differs, so keep the
      // freshly initialised critic.
      std::fprintf(stderr,
                   "[%s] critic rebuilt: the state holds an %s critic, this one is %s; starting "
                   "from fresh weights\n",
                   name_.c_str(), it->second.c_str(), kind_name(kind_));
      return Status();
    }
    return critic_->load_state(in, "");
  }
  const void* find_interface(std::string_view id) const override {
    return id == CounterSource::kInterfaceId ? static_cast<const CounterSource*>(this) : nullptr;
  }
  // CounterSource: optimiser steps taken by this critic (part of the state).
  void add_counters(std::map<std::string, int64_t>& out) const override {
    out["gradient_steps"] += gradient_steps_;
  }
  void count_gradient_steps(int64_t n) { gradient_steps_ += n; }
  ppo::PpoCritic& critic() { return *critic_; }
  const ppo::TaskShape& shape() const { return shape_; }
  const LrSchedule& lr() const { return lr_; }

 private:
  ppo::CriticKind kind_;
  std::string name_;
  ppo::TaskShape shape_;
  LrSchedule lr_;
  std::unique_ptr<ppo::PpoCritic> critic_;
  int64_t gradient_steps_ = 0;
};

class RolloutResource : public Resource {
 public:
  Status open(const ResourceContext& ctx) override {
    name_ = ctx.name;
    auto d = env_from_dependency(ctx);
    if (!d.ok()) return d.status();
    dims_ = d.value();
    gamma_ = static_cast<float>(ctx.param_double("gamma"));
    lambda_ = static_cast<float>(ctx.param_double("gae_lambda"));
    normalize_ = ctx.param_bool("normalize_advantages");
    return Status();
  }
  // Allocates the buffer for these input widths (once; again only if they change).
  Status configure(int actor_dim, int critic_dim) {
    if (buffer_ && buffer_->config().obs_dim == actor_dim &&
        buffer_->config().critic_dim == critic_dim)
      return Status();
    rl::RolloutConfig c;
    c.steps = dims_.max_cycles;
    c.envs = dims_.envs;
    c.agents = dims_.agents;
    c.obs_dim = actor_dim;
    c.critic_dim = critic_dim;
    if (std::string e = c.check(); !e.empty()) return Status::error(name_ + ": " + e);
    buffer_ = std::make_unique<rl::RolloutBuffer>(c);
    return Status();
  }
  bool configured() const { return buffer_ != nullptr; }
  rl::RolloutBuffer& buffer() { return *buffer_; }
  const EnvDims& dims() const { return dims_; }
  const std::string& name() const { return name_; }
  float gamma() const { return gamma_; }
  float lambda() const { return lambda_; }
  bool normalize() const { return normalize_; }

 private:
  std::string name_;
  EnvDims dims_;
  float gamma_ = 0.99f, lambda_ = 0.95f;
  bool normalize_ = true;
  std::unique_ptr<rl::RolloutBuffer> buffer_;
};

// ---- operators ---------------------------------------------------------------------------

// E and N from the first output's static shape ([E, N, ...]).
Status static_en(OpenContext& ctx, int out, int agents, int* E, int* N) {
  if (!ctx.static_output_known(out))
    return Status::error(ctx.node_id() + ": output shape is not static (connect obs)");
  const Shape& s = ctx.static_output_shape(out);
  *E = static_cast<int>(s[0]);
  *N = static_cast<int>(s[1]);
  if (*N != agents)
    return Status::error(ctx.node_id() + ": inputs have N = " + std::to_string(*N) +
                         " agents, the network was built for " + std::to_string(agents));
  return Status();
}

class ActOp : public Operator {
 public:
  Status open(OpenContext& ctx) override {
    auto r = ctx.require_resource<ActorResource>("actor");
    if (!r.ok()) return r.status();
    res_ = r.value();
    MF_RETURN_IF_ERROR(static_en(ctx, 0, res_->shape().agents, &E_, &N_));
    greedy_ = ctx.param_bool("greedy");
    const ppo::PpoActor& a = res_->actor();
    in_.assign(static_cast<size_t>(E_) * N_ * a.input_dim(), 0.0f);
    const int64_t block = std::min<int64_t>(ctx.block_rows(), E_);
    ws_.resize(static_cast<size_t>((E_ + block - 1) / block));
    // Warm the workspaces up to the block size so that process() never allocates.
    std::vector<int32_t> act(static_cast<size_t>(block) * N_);
    std::vector<float> logp(act.size());
    for (auto& ws : ws_)
      a.act_rows(0, static_cast<int>(block) * N_, in_.data(), rng::StreamKey{}, false, act.data(),
                 logp.data(), ws);
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    const int eb = static_cast<int>(ctx.rows().begin), ee = static_cast<int>(ctx.rows().end);
    const size_t blk = static_cast<size_t>(ctx.block_index());
    if (blk >= ws_.size()) return Status::error(ctx.node_id() + ": row block out of range");
    const ppo::PpoActor& a = res_->actor();
    ppo::build_actor_input_rows(a.config(), a.shape(), eb, ee, ctx.in(0).f32(), in_.data());
    const TickInfo& t = ctx.tick();
    const rng::StreamKey key =
        rng::StreamKey::make(t.seed, rng::stream_id("ppo.act"), static_cast<uint64_t>(t.episode),
                             static_cast<uint64_t>(t.step));
    a.act_rows(eb * N_, ee * N_, in_.data(), key, greedy_, ctx.out(0).i32(), ctx.out(1).f32(),
               ws_[blk]);
    return Status();
  }

 private:
  ActorResource* res_ = nullptr;
  int E_ = 0, N_ = 0;
  bool greedy_ = false;
  std::vector<float> in_;
  std::vector<nn::Workspace<float>> ws_;
};

class ValueOp : public Operator {
 public:
  Status open(OpenContext& ctx) override {
    auto r = ctx.require_resource<CriticResource>("critic");
    if (!r.ok()) return r.status();
    res_ = r.value();
    MF_RETURN_IF_ERROR(static_en(ctx, 0, res_->shape().agents, &E_, &N_));
    const ppo::PpoCritic& c = res_->critic();
    in_.assign(static_cast<size_t>(E_) * N_ * c.input_dim(), 0.0f);
    const int64_t block = std::min<int64_t>(ctx.block_rows(), E_);
    ws_.resize(static_cast<size_t>((E_ + block - 1) / block));
    std::vector<float> v(static_cast<size_t>(block) * N_);
    for (auto& ws : ws_) c.values_rows(0, static_cast<int>(block) * N_, in_.data(), v.data(), ws);
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    const int eb = static_cast<int>(ctx.rows().begin), ee = static_cast<int>(ctx.rows().end);
    const size_t blk = static_cast<size_t>(ctx.block_index());
    if (blk >= ws_.size()) return Status::error(ctx.node_id() + ": row block out of range");
    const ppo::PpoCritic& c = res_->critic();
    ppo::build_critic_input_rows(c.config(), res_->shape(), eb, ee, ctx.in(0).f32(), in_.data());
    c.values_rows(eb * N_, ee * N_, in_.data(), ctx.out(0).f32(), ws_[blk]);
    return Status();
  }

 private:
  CriticResource* res_ = nullptr;
  int E_ = 0, N_ = 0;
  std::vector<float> in_;
  std::vector<nn::Workspace<float>> ws_;
};

Result<RolloutResource*> require_rollout(OpenContext& ctx, int E, int N) {
  auto r = ctx.require_resource<RolloutResource>("rollout");
  if (!r.ok()) return r.status();
  RolloutResource* ro = r.value();
  if (ro->dims().envs != E || ro->dims().agents != N)
    return Status::error(ctx.node_id() + ": inputs are [E=" + std::to_string(E) +
                         ", N=" + std::to_string(N) + "], rollout '" + ro->name() +
                         "' was sized for E=" + std::to_string(ro->dims().envs) +
                         ", N=" + std::to_string(ro->dims().agents));
  return ro;
}

class StoreOp : public Operator {
 public:
  Status open(OpenContext& ctx) override {
    auto a = ctx.require_resource<ActorResource>("actor");
    if (!a.ok()) return a.status();
    auto c = ctx.require_resource<CriticResource>("critic");
    if (!c.ok()) return c.status();
    actor_ = a.value();
    critic_ = c.value();
    // E, N from the symbols bound on the inputs.
    E_ = static_cast<int>(ctx.symbol("E"));
    N_ = static_cast<int>(ctx.symbol("N"));
    if (N_ != actor_->shape().agents || N_ != critic_->shape().agents)
      return Status::error(ctx.node_id() + ": N = " + std::to_string(N_) +
                           " does not match the actor / critic");
    auto r = require_rollout(ctx, E_, N_);
    if (!r.ok()) return r.status();
    ro_ = r.value();
    return ro_->configure(actor_->actor().input_dim(), critic_->critic().input_dim());
  }
  Status process(ProcessContext& ctx) override {
    rl::RolloutBuffer& b = ro_->buffer();
    if (ctx.tick().step == 0) b.clear();
    if (b.full())
      return Status::error(ctx.node_id() + ": rollout '" + ro_->name() + "' is full (" +
                           std::to_string(b.config().steps) +
                           " steps = the env's max_cycles); the step graph ran more often");
    const int t = b.steps_stored();
    const size_t rows = static_cast<size_t>(E_) * N_;
    const float* obs = ctx.in(0).f32();
    const ppo::PpoActor& a = actor_->actor();
    const ppo::PpoCritic& c = critic_->critic();
    ppo::build_actor_input_rows(a.config(), a.shape(), 0, E_, obs, b.obs(t));
    ppo::build_critic_input_rows(c.config(), critic_->shape(), 0, E_, obs, b.critic_input(t));
    std::memcpy(b.actions(t), ctx.in(1).i32(), rows * sizeof(int32_t));
    std::memcpy(b.log_probs(t), ctx.in(2).f32(), rows * sizeof(float));
    std::memcpy(b.values(t), ctx.in(3).f32(), rows * sizeof(float));
    std::memcpy(b.rewards(t), ctx.in(4).f32(), rows * sizeof(float));
    const int32_t* trunc = ctx.in(5).i32();
    uint8_t* term = b.terminated(t);
    uint8_t* tr = b.truncated(t);
    for (int e = 0; e < E_; ++e) {
      term[e] = 0;
      tr[e] = static_cast<uint8_t>(trunc[e] != 0);
    }
    std::fill(b.truncation_values(t), b.truncation_values(t) + rows, 0.0f);
    b.commit_step();
    ctx.out(0).i32()[0] = b.steps_stored();
    return Status();
  }

 private:
  ActorResource* actor_ = nullptr;
  CriticResource* critic_ = nullptr;
  RolloutResource* ro_ = nullptr;
  int E_ = 0, N_ = 0;
};

class AdvantagesOp : public Operator {
 public:
  Status open(OpenContext& ctx) override {
    auto c = ctx.require_resource<CriticResource>("critic");
    if (!c.ok()) return c.status();
    critic_ = c.value();
    E_ = static_cast<int>(ctx.symbol("E"));
    N_ = static_cast<int>(ctx.symbol("N"));
    auto r = require_rollout(ctx, E_, N_);
    if (!r.ok()) return r.status();
    ro_ = r.value();
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    if (!ro_->configured())
      return Status::error(ctx.node_id() + ": rollout '" + ro_->name() + "' was never filled");
    rl::RolloutBuffer& b = ro_->buffer();
    const int T = b.steps_stored();
    if (T == 0) return Status::error(ctx.node_id() + ": rollout '" + ro_->name() + "' is empty");
    for (int t = 0; t + 1 < T; ++t)
      for (int e = 0; e < E_; ++e)
        if (b.truncated(t)[e] != 0)
          return Status::error(ctx.node_id() + ": env " + std::to_string(e) +
                               " was truncated at step " + std::to_string(t) +
                               ", before the last stored step; one rollout = one episode");
    const float* next = ctx.in(0).f32();
    const uint8_t* tr = b.truncated(T - 1);
    float* tv = b.truncation_values(T - 1);
    float* last = b.last_values();
    for (int e = 0; e < E_; ++e) {
      const size_t r0 = static_cast<size_t>(e) * N_;
      for (int i = 0; i < N_; ++i) {
        // Truncated: bootstrap V(s_T) at the truncation; otherwise it is the rollout's tail.
        tv[r0 + i] = tr[e] ? next[r0 + i] : 0.0f;
        last[r0 + i] = tr[e] ? 0.0f : next[r0 + i];
      }
    }
    b.compute_advantages(ro_->gamma(), ro_->lambda(), critic_->critic().value_norm());
    if (ro_->normalize()) b.normalize_advantages();
    ctx.out(0).i32()[0] = T;
    return Status();
  }

 private:
  CriticResource* critic_ = nullptr;
  RolloutResource* ro_ = nullptr;
  int E_ = 0, N_ = 0;
};

class UpdateActorOp : public Operator {
 public:
  Status open(OpenContext& ctx) override {
    auto a = ctx.require_resource<ActorResource>("actor");
    if (!a.ok()) return a.status();
    actor_ = a.value();
    auto r = ctx.require_resource<RolloutResource>("rollout");
    if (!r.ok()) return r.status();
    ro_ = r.value();
    MetricRecord& m = ctx.out_metrics(0);
    m.clear();
    for (const char* n : {"policy_loss", "entropy", "approx_kl", "clip_fraction", "grad_norm"})
      m.add(n);
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    if (!ro_->configured() || ro_->buffer().steps_stored() == 0)
      return Status::error(ctx.node_id() + ": rollout '" + ro_->name() + "' is empty");
    rl::RolloutBuffer& b = ro_->buffer();
    ppo::PpoActor& a = actor_->actor();
    const int64_t rows = static_cast<int64_t>(b.config().rows());
    for (int t = 0; t < b.steps_stored(); ++t) a.observe_inputs(b.obs(t), rows);
    a.set_lr(actor_->lr().at(ctx.tick().episode));
    const ppo::ActorStats s =
        a.train(b, ctx.tick().seed, static_cast<uint64_t>(ctx.tick().episode));
    a.commit_input_stats();
    actor_->count_gradient_steps(s.minibatches);
    MetricRecord& m = ctx.out_metrics(0);
    m.set(0, s.policy_loss);
    m.set(1, s.entropy);
    m.set(2, s.approx_kl);
    m.set(3, s.clip_fraction);
    m.set(4, s.grad_norm);
    return Status();
  }

 private:
  ActorResource* actor_ = nullptr;
  RolloutResource* ro_ = nullptr;
};

class UpdateCriticOp : public Operator {
 public:
  Status open(OpenContext& ctx) override {
    auto c = ctx.require_resource<CriticResource>("critic");
    if (!c.ok()) return c.status();
    critic_ = c.value();
    auto r = ctx.require_resource<RolloutResource>("rollout");
    if (!r.ok()) return r.status();
    ro_ = r.value();
    MetricRecord& m = ctx.out_metrics(0);
    m.clear();
    for (const char* n : {"value_loss", "grad_norm", "clip_fraction"}) m.add(n);
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    if (!ro_->configured() || ro_->buffer().steps_stored() == 0)
      return Status::error(ctx.node_id() + ": rollout '" + ro_->name() + "' is empty");
    rl::RolloutBuffer& b = ro_->buffer();
    ppo::PpoCritic& c = critic_->critic();
    const int64_t rows = static_cast<int64_t>(b.config().rows());
    for (int t = 0; t < b.steps_stored(); ++t) c.observe_inputs(b.critic_input(t), rows);
    c.set_lr(critic_->lr().at(ctx.tick().episode));
    const ppo::CriticStats s =
        c.train(b, ctx.tick().seed, static_cast<uint64_t>(ctx.tick().episode));
    c.commit_input_stats();
    critic_->count_gradient_steps(s.minibatches);
    MetricRecord& m = ctx.out_metrics(0);
    m.set(0, s.value_loss);
    m.set(1, s.grad_norm);
    m.set(2, s.clip_fraction);
    return Status();
  }

 private:
  CriticResource* critic_ = nullptr;
  RolloutResource* ro_ = nullptr;
};

}  // namespace

Status register_ppo_plugin(Registry& reg, const PluginOwner* owner, const std::string& p,
                           ppo::CriticKind kind) {
  const std::string algo = kind == ppo::CriticKind::kCentralised ? "MAPPO" : "IPPO";
  const std::string actor_t = p + ".actor", critic_t = p + ".critic", rollout_t = p + ".rollout";
  const std::vector<std::string> obs_shape = {"E", "N", "6*N"};
  const std::vector<std::string> en = {"E", "N"};
  auto use = [](std::string slot, std::string type, Access a, std::string doc) {
    return ResourceUse{std::move(slot), std::move(type), a, std::move(doc)};
  };
  {
    ResourceContract rc;
    rc.type_key = actor_t;
    rc.doc = algo +
             " shared-parameter categorical actor (PpoActor) with its Adam optimiser; identical "
             "across mappo and ippo, so a swap keeps it. Init from (seed + seed_offset).";
    rc.params = net_params("actor");
    rc.params.push_back(pspec("clip", ParamKind::kFloat, 0.2, 0.0, 10.0, "surrogate ratio clip"));
    rc.params.push_back(
        pspec("entropy_coef", ParamKind::kFloat, 0.01, 0.0, 100.0, "entropy bonus weight"));
    rc.dependencies = {env_dependency()};
    rc.provides = {std::string(CounterSource::kInterfaceId)};
    MF_RETURN_IF_ERROR(reg.add_resource(
        rc,
        [kind](const ResourceContext&) -> Result<std::unique_ptr<Resource>> {
          return std::unique_ptr<Resource>(std::make_unique<ActorResource>(kind));
        },
        owner));
  }
  {
    ResourceContract rc;
    rc.type_key = critic_t;
    rc.doc = algo + " value critic (PpoCritic, " + kind_name(kind) +
             (kind == ppo::CriticKind::kCentralised
                  ? ": env state + agent one-hot"
                  : ": the agent's own observation (+ optional one-hot)") +
             ") with Adam and ValueNorm. Loading another kind's state rebuilds it (logged).";
    rc.params = net_params("critic");
    rc.params.push_back(pspec("value_clip", ParamKind::kFloat, 0.0, 0.0, 100.0,
                              "value clipping around the rollout's values, normalised scale (0 = "
                              "off, the default: see docs/learning.md)"));
    rc.params.push_back(pspec("huber_delta", ParamKind::kFloat, 10.0, 1e-6, 1e9, "Huber delta"));
    rc.params.push_back(
        pspec("value_norm", ParamKind::kBool, false, {}, {},
              "ValueNorm on the value targets (off by default: see docs/learning.md)"));
    if (kind == ppo::CriticKind::kIndependent)
      rc.params.push_back(
          pspec("agent_id", ParamKind::kBool, false, {}, {}, "append a one-hot agent id"));
    rc.dependencies = {env_dependency()};
    rc.provides = {std::string(CounterSource::kInterfaceId)};
    MF_RETURN_IF_ERROR(reg.add_resource(
        rc,
        [kind](const ResourceContext&) -> Result<std::unique_ptr<Resource>> {
          return std::unique_ptr<Resource>(std::make_unique<CriticResource>(kind));
        },
        owner));
  }
  {
    ResourceContract rc;
    rc.type_key = rollout_t;
    rc.doc =
        "On-policy rollout of one episode (steps = the env's max_cycles, its envs and agents), "
        "GAE settings. Sized for the actor / critic inputs when the store node opens.";
    rc.params = {pspec("env", ParamKind::kString, "env", {}, {},
                       "name of the env resource (providing mf.env_shape) whose shape sizes it"),
                 pspec("gamma", ParamKind::kFloat, 0.99, 0.0, 1.0, "discount"),
                 pspec("gae_lambda", ParamKind::kFloat, 0.95, 0.0, 1.0, "GAE lambda"),
                 pspec("normalize_advantages", ParamKind::kBool, true, {}, {},
                       "normalise advantages over the rollout")};
    rc.dependencies = {env_dependency()};
    MF_RETURN_IF_ERROR(reg.add_resource(rc, resource_factory_of<RolloutResource>(), owner));
  }
  {
    OperatorContract c;
    c.name = p + ".act";
    c.doc =
        "Sample (or argmax with greedy) an action per agent row; u from "
        "StreamKey(seed, \"ppo.act\", episode, step).uniform(env, agent). Shardable.";
    c.inputs = {port("obs", kTypeTensorF32, obs_shape, "observations (env.observe obs)")};
    c.outputs = {port("actions", kTypeTensorI32, en, "discrete actions 0..4"),
                 port("log_probs", kTypeTensorF32, en, "log pi(a | o)")};
    c.params = {pspec("greedy", ParamKind::kBool, false, {}, {}, "argmax instead of sampling")};
    c.resources = {use("actor", actor_t, Access::kRead, "the policy")};
    c.shardable = true;
    MF_RETURN_IF_ERROR(reg.add_operator(c, operator_factory_of<ActOp>(), owner));
  }
  {
    OperatorContract c;
    c.name = p + ".value";
    c.doc = "Critic values per agent row (critic scale) of observations; " +
            std::string(kind == ppo::CriticKind::kCentralised
                            ? "the centralised input is the env state (= all N observations) "
                              "+ agent one-hot"
                            : "the independent input is the agent's own observation") +
            ". Shardable.";
    c.inputs = {port("obs", kTypeTensorF32, obs_shape, "observations (env.observe obs)")};
    c.outputs = {port("values", kTypeTensorF32, en, "V per agent row")};
    c.resources = {use("critic", critic_t, Access::kRead, "the critic")};
    c.shardable = true;
    MF_RETURN_IF_ERROR(reg.add_operator(c, operator_factory_of<ValueOp>(), owner));
  }
  {
    OperatorContract c;
    c.name = p + ".store";
    c.doc =
        "Appends one step to the rollout (cleared at step 0 of each episode): actor and critic "
        "inputs built from obs, actions, log-probs, values, reward (raw or shaped — whichever is "
        "connected), truncation flags. Bootstrap values are added by advantages.";
    c.inputs = {port("obs", kTypeTensorF32, obs_shape, "observations the actions were taken on"),
                port("actions", kTypeTensorI32, en, "actions taken"),
                port("log_probs", kTypeTensorF32, en, "their log-probabilities"),
                port("values", kTypeTensorF32, en, "V(s_t), critic scale"),
                port("reward", kTypeTensorF32, en, "reward to learn from"),
                port("truncated", kTypeTensorI32, {"E"}, "1 where the episode was truncated")};
    c.outputs = {port("stored", kTypeTensorI32, {"1"}, "steps stored so far")};
    c.resources = {use("rollout", rollout_t, Access::kWrite, "the rollout"),
                   use("actor", actor_t, Access::kRead, "actor input layout"),
                   use("critic", critic_t, Access::kRead, "critic input layout")};
    MF_RETURN_IF_ERROR(reg.add_operator(c, operator_factory_of<StoreOp>(), owner));
  }
  {
    OperatorContract c;
    c.name = p + ".advantages";
    c.doc =
        "Bootstrap V(s_T) at the truncation of the last stored step (or as the tail value), "
        "GAE(lambda) with ValueNorm denormalisation, advantage normalisation.";
    c.inputs = {port("next_values", kTypeTensorF32, en,
                     "critic values of the observation after the last stored step")};
    c.outputs = {port("ready", kTypeTensorI32, {"1"}, "steps in the rollout (an ordering edge)")};
    c.resources = {use("rollout", rollout_t, Access::kWrite, "the rollout"),
                   use("critic", critic_t, Access::kRead, "value normaliser")};
    MF_RETURN_IF_ERROR(reg.add_operator(c, operator_factory_of<AdvantagesOp>(), owner));
  }
  {
    OperatorContract c;
    c.name = p + ".update_actor";
    c.doc =
        "PPO clipped-surrogate epochs on the rollout (minibatches from (seed, \"rl.minibatch\", "
        "episode, epoch)); then the rollout's inputs join the input normaliser.";
    c.inputs = {port("ready", kTypeTensorI32, {"1"}, "advantages.ready")};
    c.outputs = {PortSpec{"stats", std::string(kTypeMetrics), {}, "update statistics", false}};
    c.resources = {use("actor", actor_t, Access::kWrite, "the actor to train"),
                   use("rollout", rollout_t, Access::kRead, "the rollout")};
    MF_RETURN_IF_ERROR(reg.add_operator(c, operator_factory_of<UpdateActorOp>(), owner));
  }
  {
    OperatorContract c;
    c.name = p + ".update_critic";
    c.doc =
        "PPO value epochs (clipped Huber, ValueNorm) on the rollout, same minibatches as the "
        "actor; then the rollout's inputs join the input normaliser.";
    c.inputs = {port("ready", kTypeTensorI32, {"1"}, "advantages.ready")};
    c.outputs = {PortSpec{"stats", std::string(kTypeMetrics), {}, "update statistics", false}};
    c.resources = {use("critic", critic_t, Access::kWrite, "the critic to train"),
                   use("rollout", rollout_t, Access::kRead, "the rollout")};
    MF_RETURN_IF_ERROR(reg.add_operator(c, operator_factory_of<UpdateCriticOp>(), owner));
  }
  return Status();
}

}  // namespace mf::ppo_plugin
